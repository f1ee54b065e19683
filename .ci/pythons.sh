# The Pythons the project supports and where they are on this machine; sourced by .ci/setup
# and .ci/run.

# The supported minor releases, from pyproject.toml's requires-python (">=3.LO,<3.HI"): "LO HI".
supported_range() {
  sed -n 's/^requires-python = ">=3\.\([0-9]*\),<3\.\([0-9]*\)"$/\1 \2/p' pyproject.toml
}

# An interpreter that runs for NAME (a command or a path), printed as a path: the command
# itself, else, for a name python3.N, pyenv's installed release of it (pyenv's shim for
# python3.13 refuses to run unless 3.13 is the selected version, though it is installed).
resolve_python() {
  local name=$1 found=""
  if "$name" -c 'import sys' > /dev/null 2>&1; then
    command -v "$name" || echo "$name"
    return 0
  fi
  if [[ "$name" =~ ^python3\.[0-9]+$ ]] && command -v pyenv > /dev/null 2>&1; then
    found=$(ls -d "$(pyenv root)"/versions/3.*/bin/"$name" 2> /dev/null | sort -V | tail -n 1)
    if [ -n "$found" ] && "$found" -c 'import sys' > /dev/null 2>&1; then
      echo "$found"
      return 0
    fi
  fi
  return 1
}

# "MAJOR MINOR" of an interpreter.
python_release() {
  "$1" -c 'import sys; print("%d %d" % sys.version_info[:2])'
}

# The supported releases that run here, newest first, as "python3.N=PATH" words.
supported_here() {
  local lo hi m path
  read -r lo hi < <(supported_range)
  for ((m = hi - 1; m >= lo; m--)); do
    if path=$(resolve_python "python3.$m"); then
      echo "python3.$m=$path"
    fi
  done
}
