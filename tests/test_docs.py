"""What a newcomer meets first: the configs at the top of the checkout, a README of one
screenful or so that names the commands and where to read on, and the documentation site's
pages, each one there and the configuration reference generated from the schemas."""
from __future__ import annotations

import dataclasses
import re
import sys

import yaml

from tests.conftest import REPO

README_LINES_MAX = 250


def _nav_pages(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    if isinstance(node, dict):
        return [p for v in node.values() for p in _nav_pages(v)]
    return [p for v in node for p in _nav_pages(v)]


def test_the_top_of_the_checkout_shows_the_configs_beside_the_code():
    top = {p.name for p in REPO.iterdir() if p.is_dir()}
    assert {"conf", "pipeline", "stages", "tests", "docs"} <= top
    assert not (REPO / "pipeline" / "conf").exists()
    from pipeline.paths import CONF_DIR

    assert CONF_DIR == REPO / "conf" and (CONF_DIR / "config.yaml").is_file()


def test_the_readme_is_short_and_keeps_the_commands_ci_runs():
    text = (REPO / "README.md").read_text()
    assert len(text.splitlines()) <= README_LINES_MAX
    # .ci/run calls exactly the README's test command
    assert "bash .ci/setup && .venv/bin/python -m pytest" in text
    assert "bash .ci/setup && .venv/bin/python -m pytest" in (REPO / ".ci" / "run").read_text()
    assert "## References" in text
    for link in re.findall(r"\]\((docs/[^)#]+)", text):
        assert (REPO / link).is_file(), link


def test_every_page_of_the_site_is_there_and_every_page_is_in_it():
    conf = yaml.safe_load((REPO / "mkdocs.yml").read_text())
    pages = _nav_pages(conf["nav"])
    docs = REPO / conf["docs_dir"]
    assert all((docs / p).is_file() for p in pages), pages
    written = {str(p.relative_to(docs)) for p in docs.rglob("*.md")}
    assert written == set(pages)


def test_the_configuration_reference_covers_every_schema_field():
    sys.path.insert(0, str(REPO / "docs" / "hooks"))
    try:
        import config_reference
    finally:
        sys.path.pop(0)
    from stages import params

    page = config_reference.reference()
    for cls, path in ((params.StageParams, "stage"), (params.ProfileParams, "profile"),
                      (params.RobustnessParams, "robustness")):
        assert f"## `{path}`" in page
        for f in dataclasses.fields(cls):
            assert f"| `{f.name}` |" in page, (path, f.name)
    for path in ("task", "task.start", "object", "pipeline.stages", "stage.simulate.track",
                 "stage.fabricate.servos"):
        assert f"`{path}`" in page, path
    # the checks' metadata and the fields' comments come through
    assert "| `mu` | float | `0.8` | > 0 | hand-object Coulomb friction |" in page
