"""Composing the project's config from a command line's overrides, as Hydra's app would, and
the one line that names the key when composing fails. The app, the Python API and the
multi-task design compose through here (none of them imports another for it)."""
from __future__ import annotations

from typing import Any, Sequence

from omegaconf import DictConfig

from pipeline import schema
from pipeline.errors import ConfigError, OutputError
from pipeline.paths import CONF_DIR

#: config groups whose options are files under conf/<group>/
GROUPS = ("task", "object", "hand", "stage", "profile", "pipeline", "robustness", "grasp")


def group_options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


def _causes(exc: BaseException) -> list[BaseException]:
    out, seen = [], set()
    cur: BaseException | None = exc
    while cur is not None and id(cur) not in seen:
        seen.add(id(cur))
        out.append(cur)
        cur = cur.__cause__ or cur.__context__
    return out


def _yaml_line(err: BaseException) -> str | None:
    """A YAML syntax error as file, line and column, and what the parser expected."""
    mark = getattr(err, "problem_mark", None)
    if mark is None:
        return None
    where = f"{mark.name}, line {mark.line + 1}, column {mark.column + 1}"
    what = ": ".join(x for x in (getattr(err, "context", None), getattr(err, "problem", None))
                     if x)
    return f"config error: {where}: YAML syntax: {what or type(err).__name__}"


def _list_index(overrides: Sequence[str], key: str, child: str) -> str:
    """``key[i]`` for the element of a list override that holds ``child``, else ``key``."""
    try:
        from hydra.core.override_parser.overrides_parser import OverridesParser

        for ov in OverridesParser.create().parse_overrides(list(overrides)):
            if ov.key_or_group.lstrip("+~") == key:
                value = ov.value()
                if isinstance(value, list):
                    for i, item in enumerate(value):
                        if isinstance(item, dict) and child in item:
                            return f"{key}[{i}]"
    except Exception:  # the override itself is malformed: name the key without the index
        pass
    return key


def _within(key: str, parent: str) -> bool:
    """``key`` is ``parent`` or lies inside it (``a.b`` and ``a.b[0].c`` are in ``a.b``)."""
    return key == parent or key.startswith(parent + ".") or key.startswith(parent + "[")


def explain(exc: BaseException, overrides: Sequence[str] = ()) -> str:
    """One line, naming the key (and the file, for an error in a config file), for an error
    Hydra, OmegaConf or YAML raised while composing."""
    import re

    from hydra.errors import MissingConfigException, OverrideParseException

    from pipeline.validate import did_you_mean

    if isinstance(exc, (ConfigError, OutputError)):
        return exc.line()
    if isinstance(exc, MissingConfigException):
        missing = getattr(exc, "missing_cfg_file", "") or ""
        group = missing.rsplit("/", 1)[0] if "/" in missing else ""
        if group in GROUPS:
            name = missing.rsplit("/", 1)[1]
            options = group_options(group)
            return ConfigError(group, "allowed: " + ", ".join(options)
                               + did_you_mean(name, options), name).line()
        return f"config error: {str(exc).splitlines()[0]}"
    if isinstance(exc, OverrideParseException):
        return f"config error: override {exc.override!r}: {str(exc.message).splitlines()[0]}"
    chain = _causes(exc)
    for err in chain:
        line = _yaml_line(err)
        if line:
            return line
    outer = str(exc).splitlines()[0] if str(exc) else ""
    in_file = re.match(r"In '([^']+)':", outer)
    overridden = re.match(r"Could not (?:override|append to config)\.? ?'?([^'.]*(?:\.[^'.]+)*)'?",
                          outer)
    cause = next((c for c in chain if getattr(c, "full_key", None)), chain[-1])
    full_key = str(getattr(cause, "full_key", "") or "")
    msg = str(getattr(cause, "msg", None) or cause).strip().splitlines()
    first = msg[0] if msg else type(cause).__name__
    suffix = f" (in {in_file.group(1)})" if in_file else ""
    # the override's key as OmegaConf names it (list items as [i])
    target = re.sub(r"\.(\d+)(?=\.|$)", r"[\1]", overridden.group(1)) if overridden else ""
    if overridden and full_key and not _within(full_key, target) \
            and not _within(target, full_key):
        # a key inside a structured value of the override (a motion segment)
        full_key = _list_index(overrides, overridden.group(1), full_key) + "." + full_key
    if not full_key:
        return f"config error: {first}{suffix}"
    if re.search(r"not in struct|not in '|Key '.*' not in", first):
        parent = getattr(cause, "parent_node", None)
        options: list[str] = []
        try:
            options = [str(k) for k in parent.keys()] if parent is not None else []
        except Exception:
            options = []
        name = full_key.rsplit(".", 1)[-1]
        hint = did_you_mean(name, options)
        if not hint and full_key == target and "not in struct" in first \
                and outer.startswith("Could not override"):
            # an open node (no structured schema): Hydra overrides only the keys its files
            # give; + adds one, which the node's own schema then checks
            hint = (f" in the composed config (+{overridden.group(1)}=... adds a key its "
                    "schema allows)")
        return f"config error: {full_key}: unknown key{hint}{suffix}"
    conv = re.match(r"Value '(.*)' of type '(\w+)' could not be converted to (\w+)", first)
    if conv:
        want = {"Float": "a number", "Integer": "an integer", "Boolean": "true or false"}.get(
            conv.group(3), conv.group(3))
        return f"config error: {full_key}: must be {want} (got {conv.group(1)!r}){suffix}"
    return f"config error: {full_key}: {first}{suffix}"


def compose_config(args: Sequence[str], config_name: str = "config",
                   sources: list[str] | None = None) -> DictConfig:
    """Compose the config as Hydra's app would, from the same files and overrides, after
    checking that no file or override names code (:mod:`pipeline.guard`). ``sources``, if
    given, receives the search path the composition used, as ``scheme://path`` (Hydra's
    config sources: ``file``, ``pkg``, ``structured``).

    The project's configs are composed in a Hydra context of their own; a context someone
    else initialised (a notebook's ``initialize``, a Hydra app of theirs, our own app's) is
    set aside meanwhile and restored after."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from pipeline import guard

    guard.check_overrides(args)
    schema.register()
    gh = GlobalHydra.instance()
    outer = gh.hydra if gh.is_initialized() else None
    gh.clear()
    try:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            guard.check_sources(config_name, args)
            cfg = compose(config_name, overrides=list(args))
            if sources is not None:  # the search path with the command line's additions
                loader: Any = gh.config_loader()
                _, repo = loader._parse_overrides_and_create_caching_repo(config_name,
                                                                          list(args))
                sources.extend(f"{src.scheme()}://{src.path}" for src in repo.get_sources())
            return cfg
    finally:
        if outer is not None:  # the context manager swapped the singleton: ask for it anew
            GlobalHydra.instance().clear()
            GlobalHydra.instance().initialize(outer)


def checked_config(args: Sequence[str]) -> DictConfig:
    """The config of one run composed from ``args`` and validated as a run would be before
    anything is computed; any error as the one-line ConfigError."""
    from pipeline.runner import prepare

    try:
        cfg = compose_config(args)
        prepare(cfg)
    except ConfigError:
        raise
    except Exception as exc:
        raise ConfigError.from_line(explain(exc, args)) from exc
    return cfg
