#!/usr/bin/env bash
# Checks that every shell command README.md shows can run on a fresh Debian 12 machine after
# the README's own setup step, in the README's order (called from .ci/run; cheap, no build):
#
#  * scripts/setup.sh comes before the first README command that needs what it installs;
#  * every program a ```sh block runs is a shell builtin, part of Debian's base system
#    (a package of priority required/important, e.g. coreutils, sed, grep), installed by
#    scripts/setup.sh (one of its apt packages or rust/web tools), a repository script, or
#    made by an EARLIER README command (`handsynth` by `cargo install --locked --path
#    crates/cli`, `python`/`pip` by the venv's activation, `pytest` by `pip install pytest`
#    or by a local package's extra, `pip install "./crates/py[test]"`, read from its
#    pyproject.toml);
#  * no literal `[placeholder]` words (a command is shown as it runs);
#  * `cargo install` always has --locked; `cargo run/test/build -p PKG [--bin BIN]` name a
#    workspace package and binary;
#  * the same holds, recursively, for the programs inside each repository script the README
#    runs (each must exist, be executable and parse with `bash -n`), where a script may also
#    use what it installs itself (a venv's python, `$CARGO_HOME/bin` tools setup.sh installs);
#  * a Python script the README runs imports only the standard library and modules an earlier
#    README `pip install` provides; so do the test files of a `pytest DIR` it runs (every
#    module they import, also inside functions and by pytest.importorskip);
#  * scripts/setup.sh --check then runs in a fresh HOME with no CARGO_HOME, to show that it
#    reports (not crashes on) a machine without Rust.
#
# Exit 1 with one line per problem (README line and command). Needs python3 and dpkg.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$here"
readme="${1:-README.md}"
[ -f "$readme" ] || { echo "check-readme: not found: $readme" >&2; exit 1; }

tools="$(bash scripts/setup.sh --print-tools | tr '\n' ' ')"
apt_pkgs="$(sed -n '/^APT_PACKAGES=(/,/^)/p' scripts/setup.sh | sed 's/#.*//; s/APT_PACKAGES=(//; s/)//' | tr -s ' \n' ' ')"
meta="$(cargo metadata --no-deps --format-version 1 --offline 2>/dev/null || cargo metadata --no-deps --format-version 1)"

README="$readme" TOOLS="$tools" APT_PKGS="$apt_pkgs" META="$meta" python3 - <<'PY'
import json, os, re, shlex, shutil, subprocess, sys

readme = os.environ["README"]
setup_tools = set(os.environ["TOOLS"].split())
apt_pkgs = set(os.environ["APT_PKGS"].split())
meta = json.loads(os.environ["META"])
packages = {p["name"]: {t["name"] for t in p["targets"] if "bin" in t["kind"]} for p in meta["packages"]}
problems = []

BUILTINS = set("""
. : [ [[ alias bg break builtin cd command continue declare echo eval exec exit export false
fg getopts hash jobs kill let local printf pwd read readonly return set shift shopt source
test trap true type typeset ulimit umask unalias unset wait
if then else elif fi for while until do done case esac in function time ! { } select
""".split())

_pkg_cache = {}
def debian_base(cmd):
    """True when cmd comes from a Debian package of priority required/important or from
    one of setup.sh's apt packages."""
    path = shutil.which(cmd)
    if not path:
        return False
    real = os.path.realpath(path)
    for p in dict.fromkeys([path, real, "/usr" + path if not path.startswith("/usr") else path[4:]]):
        if p in _pkg_cache:
            return _pkg_cache[p]
        r = subprocess.run(["dpkg", "-S", p], capture_output=True, text=True)
        if r.returncode != 0:
            continue
        ok = False
        for pkg in {l.split(":")[0].strip() for l in r.stdout.splitlines() if ":" in l}:
            if pkg in apt_pkgs:
                ok = True
                break
            pr = subprocess.run(["dpkg-query", "-W", "-f=${Priority}", pkg], capture_output=True, text=True)
            if pr.stdout.strip() in ("required", "important"):
                ok = True
                break
        _pkg_cache[p] = ok
        return ok
    return False

SPLIT = re.compile(r"\s*(?:&&|\|\||[|;&()]|\$\()\s*")

def commands(line):
    """The simple commands of one shell line: lists of words, without comments, redirections,
    leading variable assignments (also of arrays) and case patterns."""
    line = re.sub(r"^\s*[^\s()]+(\|[^\s()]+)*\)\s", " ", line)   # case pattern `a|b) cmd`
    try:
        lex = shlex.shlex(line, posix=True, punctuation_chars=";&|()<>")
        lex.whitespace_split = True
        lex.commenters = "#"
        toks = list(lex)
    except ValueError:
        return None
    out, cur, i = [], [], 0
    while i < len(toks):
        t = toks[i]
        if t and set(t) <= set(";&|()<>"):
            if "<" in t or ">" in t:
                if cur and cur[-1].isdigit():
                    cur.pop()          # the fd of `2>`
                i += 2                 # the operator and its target
                continue
            if cur:
                out.append(cur)
            cur = []
        elif re.match(r"^[A-Za-z_][A-Za-z0-9_]*\+?=$", t) and i + 1 < len(toks) and toks[i + 1] == "(":
            while i < len(toks) and toks[i] != ")":
                i += 1                 # an array assignment `a=(...)`
        else:
            cur.append(t)
        i += 1
    if cur:
        out.append(cur)
    res = []
    for c in out:
        while c and (re.match(r"^[A-Za-z_][A-Za-z0-9_]*(\[[^]]*\])?\+?=", c[0]) or c[0] in ("then", "do", "else", "!", "time", "{", "exec", "command", "nice", "timeout", "sudo")):
            if c[0] == "timeout" and len(c) > 1:
                c = c[2:]
            else:
                c = c[1:]
        if c:
            res.append(c)
    return res

def sh_lines(text):
    """(line number, logical line) of a shell text: continuation lines joined, heredoc
    bodies skipped."""
    lines = text.split("\n")
    i, out = 0, []
    while i < len(lines):
        n, l = i + 1, lines[i]
        while l.endswith("\\") and i + 1 < len(lines):
            i += 1
            l = l[:-1] + " " + lines[i]
        a = re.match(r"^\s*[A-Za-z_][A-Za-z0-9_]*\+?=\(([^)]*)$", l)
        if a:                      # a multi-line array: its words are data, not commands
            while i + 1 < len(lines) and ")" not in re.sub(r"#.*", "", lines[i + 1]):
                i += 1
            i += 2
            continue
        m = re.search(r"<<-?\s*['\"]?([A-Za-z_]+)['\"]?", l)
        out.append((n, re.sub(r"<<-?\s*['\"]?[A-Za-z_]+['\"]?", "", l)))
        i += 1
        if m:
            while i < len(lines) and lines[i].strip() != m.group(1):
                i += 1
            i += 1
    return out

checked_scripts = {}

def check_script(path, where):
    """A repository shell script: exists, executable, parses, its programs are available."""
    if path in checked_scripts:
        return
    checked_scripts[path] = True
    if not os.path.isfile(path):
        problems.append(f"{where}: not found: {path}")
        return
    if not os.access(path, os.X_OK):
        problems.append(f"{where}: {path} is not executable")
    if path.endswith(".py"):
        return
    r = subprocess.run(["bash", "-n", path], capture_output=True, text=True)
    if r.returncode:
        problems.append(f"{where}: {path} does not parse: {r.stderr.strip()}")
        return
    text = open(path).read()
    funcs = set(re.findall(r"^\s*([A-Za-z_][A-Za-z0-9_-]*)\s*\(\)\s*\{", text, re.M))
    for n, line in sh_lines(text):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        for c in commands(s) or []:
            check_program(c, f"{path}:{n}", made=funcs, in_script=path)

made_by_readme = set()

def check_program(c, where, made=frozenset(), in_script=None):
    prog = c[0]
    if prog in BUILTINS or prog in made or prog in made_by_readme:
        pass
    elif "$" in prog or prog.startswith("-") or prog.endswith(")") or prog in ("*)", ";;"):
        # A variable (a venv's python, "$here/...", "${cmd[@]}"): what the script set up itself.
        m = re.match(r'^"?\$\{?(here|root)\}?/(.+?)"?$', prog)
        if m and in_script:
            check_script(m.group(2), where)
    elif "/" in prog:
        p = os.path.normpath(prog)
        if p.startswith(("scripts/", "crates/", "fixtures/", "tests/", ".ci/")):
            check_script(p, where)
        elif prog.startswith(".venv/") or prog.startswith("out/"):
            pass
        else:
            problems.append(f"{where}: `{prog}` is not a repository script and not installed by scripts/setup.sh")
    elif prog in setup_tools or debian_base(prog):
        pass
    elif prog == "python" and in_script is None:
        problems.append(f"{where}: `python` before the README activates a venv (use python3)")
    else:
        problems.append(f"{where}: `{prog}` is neither installed by scripts/setup.sh, nor Debian base, nor made by an earlier README command")
    if prog == "cargo" and len(c) > 1:
        check_cargo(c, where, readme=in_script is None)
    if prog in ("python", "python3") and len(c) > 1 and c[1].endswith(".py"):
        check_python_script(c[1], where)
    if in_script is None and (prog == "pytest" or (prog in ("python", "python3") and c[1:3] == ["-m", "pytest"])):
        for a in c[1:] if prog == "pytest" else c[3:]:
            if not a.startswith("-") and os.path.isdir(a):
                check_python_tests(a, where)
    if prog in ("bash", "sh") and len(c) > 1 and not c[1].startswith("-"):
        check_script(os.path.normpath(c[1]), where)

def check_cargo(c, where, readme):
    sub = c[1]
    if not readme:
        return   # scripts may resolve afresh on purpose (setup.sh's wasm-bindgen-cli says why)
    if sub == "install" and "--path" in c:
        if "--locked" not in c:
            problems.append(f"{where}: `cargo install` without --locked re-resolves the dependencies: {' '.join(c)}")
        path = c[c.index("--path") + 1]
        pkgs = [p for p in meta["packages"] if os.path.samefile(os.path.dirname(p["manifest_path"]), path)] if os.path.isdir(path) else []
        if not pkgs:
            problems.append(f"{where}: cargo install --path {path}: no workspace package there")
        for p in pkgs:
            made_by_readme.update(t["name"] for t in p["targets"] if "bin" in t["kind"])
    elif sub == "install" and "--locked" not in c:
        problems.append(f"{where}: `cargo install` without --locked: {' '.join(c)}")
    if sub in ("run", "test", "build", "check", "bench") and "-p" in c:
        pkg = c[c.index("-p") + 1]
        if pkg not in packages:
            problems.append(f"{where}: cargo {sub} -p {pkg}: no such workspace package")
        elif "--bin" in c and c[c.index("--bin") + 1] not in packages[pkg]:
            problems.append(f"{where}: cargo {sub} -p {pkg} --bin {c[c.index('--bin') + 1]}: no such binary")

pip_installed = set()
PIP_MODULES = {"opencv-python": "cv2", "opencv-python-headless": "cv2", "pyyaml": "yaml", "pillow": "PIL"}
PIP_DEPS = {"opencv-python": ["numpy"], "opencv-python-headless": ["numpy"]}

def pip_install(req, seen=None):
    """Records what `pip install REQ` provides: the distribution's module and command
    names, and for a local folder (`./crates/py[test]`) its pyproject's project name,
    dependencies and the requested extras, recursively (an extra may name the project's own
    other extras, `handsynth[ray]`)."""
    seen = set() if seen is None else seen
    m = re.match(r"^\s*([^<>=!~\[;\s]+)\s*(?:\[([^\]]*)\])?", req)
    if not m or req in seen:
        return
    seen.add(req)
    name, extras = m.group(1), [e.strip() for e in (m.group(2) or "").split(",") if e.strip()]
    if "/" in name or name in (".", ".."):
        path = os.path.join(name, "pyproject.toml")
        if not os.path.isfile(path):
            problems.append(f"pip install {req}: no pyproject.toml in {name}")
            return
        import tomllib
        project = tomllib.load(open(path, "rb")).get("project", {})
        pname = project.get("name", "").lower()
        pip_installed.add(pname.replace("-", "_"))
        for d in project.get("dependencies", []):
            pip_install(d, seen)
        optional = project.get("optional-dependencies", {})
        for e in extras:
            if e not in optional:
                problems.append(f"pip install {req}: {path} has no extra [{e}]")
            for d in optional.get(e, []):
                dn = re.match(r"^\s*([^<>=!~\[;\s]+)", d).group(1).lower()
                pip_install(name + d[len(dn):] if dn == pname else d, seen)
        return
    name = name.lower()
    pip_installed.add(PIP_MODULES.get(name, name.replace("-", "_")))
    pip_installed.update(PIP_DEPS.get(name, []))
    made_by_readme.add(name)  # pytest, maturin, ... as commands

def python_imports(path):
    """The top-level modules a Python file imports (also inside functions, and by
    pytest.importorskip), relative imports left out."""
    text = open(path).read()
    mods = set(re.findall(r"^\s*import\s+([A-Za-z_][A-Za-z0-9_]*)", text, re.M))
    mods |= set(re.findall(r"^\s*from\s+([A-Za-z_][A-Za-z0-9_]*)[.\w]*\s+import", text, re.M))
    mods |= set(re.findall(r"importorskip\(\s*[\"']([A-Za-z_][A-Za-z0-9_]*)", text))
    return mods

def check_python_script(path, where):
    if not os.path.isfile(path):
        problems.append(f"{where}: not found: {path}")
        return
    for m in sorted(python_imports(path)):
        if m in sys.stdlib_module_names or m == "__future__" or m in pip_installed:
            continue
        problems.append(f"{where}: {path} imports `{m}`, which no earlier README `pip install` provides")

def check_python_tests(folder, where):
    """The test files under `folder` (what `pytest folder` collects) import only the
    standard library, their own folder's modules and what an earlier `pip install` gave."""
    for dirpath, _, files in os.walk(folder):
        local = {f[:-3] for f in files if f.endswith(".py")}
        for f in sorted(files):
            if not f.endswith(".py"):
                continue
            path = os.path.join(dirpath, f)
            for m in sorted(python_imports(path)):
                if m in sys.stdlib_module_names or m == "__future__" or m in pip_installed or m in local:
                    continue
                problems.append(f"{where}: {path} imports `{m}`, which no earlier README `pip install` provides")

text = open(readme).read()
in_block, block_lang, n_cmds, setup_ran = False, "", 0, False
for n, line in enumerate(text.split("\n"), 1):
    if line.startswith("```"):
        if in_block:
            in_block = False
        else:
            in_block, block_lang = True, line[3:].strip()
        continue
    if not in_block or block_lang not in ("sh", "bash", "shell", "console"):
        continue
    s = line.strip()
    if not s or s.startswith("#"):
        continue
    cs = commands(s)
    if cs is None:
        problems.append(f"{readme}:{n}: does not parse: {line.strip()}")
        continue
    for c in cs:
        n_cmds += 1
        for w in c:
            if re.match(r"^\[[^\]]+\]$", w):
                problems.append(f"{readme}:{n}: `{w}` is a placeholder, not an argument: show the command as it runs")
        check_program(c, f"{readme}:{n}")
        prog = c[0]
        if os.path.normpath(prog) == "scripts/setup.sh":
            setup_ran = True
        elif prog in setup_tools and not debian_base(prog) and not setup_ran:
            problems.append(f"{readme}:{n}: `{prog}` (installed by scripts/setup.sh) is used before the README runs scripts/setup.sh")
        if prog == "python3" and c[1:3] == ["-m", "venv"]:
            venv = c[3]
        if prog in (".", "source") and len(c) > 1 and c[1].endswith("/bin/activate"):
            made_by_readme.update(["python", "pip", "python3"])
        if prog in ("pip", "pip3") or (prog in ("python", "python3") and c[1:4] == ["-m", "pip", "install"]):
            args = c[c.index("install") + 1:] if "install" in c else []
            for a in args:
                if not a.startswith("-"):
                    pip_install(a)
print(f"check-readme: {n_cmds} commands in {readme}, {len(checked_scripts)} scripts they run")
if problems:
    print("\n".join(problems))
    sys.exit(1)
PY

# setup.sh's check mode on a machine without Rust (fresh HOME, no CARGO_HOME, a PATH without
# cargo): it must list what is missing and exit 1, not fail in another way.
fresh="$(mktemp -d)"
trap 'rm -rf "$fresh"' EXIT
set +e
env -i HOME="$fresh" PATH=/usr/bin:/bin bash scripts/setup.sh --check rust web >"$fresh/out" 2>&1
rc=$?
set -e
if [ "$rc" != 1 ] || ! grep -q "missing: rust" "$fresh/out"; then
    echo "check-readme: scripts/setup.sh --check in a fresh HOME gave exit $rc:" >&2
    cat "$fresh/out" >&2
    exit 1
fi
echo "check-readme: setup.sh --check in a fresh HOME without Rust lists: $(grep missing "$fresh/out" | tr '\n' ' ')"
echo "check-readme: ok"
