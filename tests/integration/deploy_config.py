"""check_deploy.py (a), (b): deploy/vitrined.conf parses, its commented-out `# name = value` lines
are the real defaults, and it names every setting `vitrined --help` lists and nothing else."""
import os
import re

from vitrine_test.deploy import EXAMPLE, VITRINED, check, run, print_config, parse_size


# ---- (a), (b): the example config ---------------------------------------------------------------

NAME = r"([a-z][a-z0-9-]*)"
ACTIVE_RE = re.compile(r"^\s*" + NAME + r"\s*=\s*(.*?)\s*$")
DEFAULT_RE = re.compile(r"^#\s?" + NAME + r"\s*=\s*(.*?)\s*$")
EXAMPLE_RE = re.compile(r"^#\s*e\.g\.\s+" + NAME + r"\s*=\s*(.*?)\s*$")


def read_example():
    """The example's lines: active {name: value}, defaults {name: (lineno, value)} for
    `# name = value`, examples {name: value} for `# e.g. name = value`, and all names in
    order (with repeats)."""
    active, defaults, examples, names = {}, {}, {}, []
    with open(EXAMPLE) as f:
        lines = f.read().splitlines()
    for i, line in enumerate(lines):
        m = EXAMPLE_RE.match(line)
        if m:
            examples[m.group(1)] = m.group(2)
            names.append(m.group(1))
            continue
        m = DEFAULT_RE.match(line)
        if m:
            defaults[m.group(1)] = (i, m.group(2))
            names.append(m.group(1))
            continue
        m = ACTIVE_RE.match(line.split("#", 1)[0])
        if m:
            active[m.group(1)] = m.group(2)
            names.append(m.group(1))
    return lines, active, defaults, examples, names


def help_settings():
    rc, out, err = run([VITRINED, "--help"])
    names = []
    for line in out.splitlines():
        m = re.match(r"^\s+--([a-z][a-z0-9-]*)", line)
        if m and m.group(1) not in ("config", "print-config"):
            names.append(m.group(1))
    return rc, names


def check_example(tmp):
    lines, active, defaults, examples, names = read_example()
    builtin, err = print_config()
    check("vitrined --print-config (no config file) works", builtin is not None, err)
    builtin = builtin or {}
    as_is, err = print_config("--config", EXAMPLE)
    check("vitrined --config deploy/vitrined.conf --print-config works", as_is is not None, err)
    as_is = as_is or {}

    # The example's active lines are in effect, as written.
    for name, value in sorted(active.items()):
        want = value
        if parse_size(value) is not None and re.search(r"[kmgtKMGT]", value):
            want = str(parse_size(value))
        check(f"example: '{name} = {value}' is in effect", as_is.get(name) == want,
              f"--print-config says {name} = {as_is.get(name)!r}")
    # Everything else is the built-in default.
    rest = {k: v for k, v in as_is.items() if k not in active and builtin.get(k) != v}
    check("example: only its active lines differ from the defaults", not rest, rest)

    # Uncommenting `# name = value` lines must change nothing: they are the defaults.
    copy = list(lines)
    for name, (i, value) in defaults.items():
        copy[i] = f"{name} = {value}"
    uncommented = os.path.join(tmp, "vitrined-uncommented.conf")
    with open(uncommented, "w") as f:
        f.write("\n".join(copy) + "\n")
    un, err = print_config("--config", uncommented)
    check(f"example with its {len(defaults)} '# name = value' lines uncommented parses",
          un is not None, err)
    un = un or {}
    for name, (i, value) in sorted(defaults.items()):
        check(f"example default '{name} = {value}' (line {i + 1}) is the real default",
              name in builtin and un.get(name) == builtin.get(name),
              f"uncommented it gives {un.get(name)!r}, the default is {builtin.get(name)!r}")
    # `# e.g.` lines are for settings with no fixed default (found at start-up, or none).
    for name in sorted(examples):
        check(f"example: '{name}' (shown as 'e.g.') has no fixed default",
              builtin.get(name) == "", f"its default is {builtin.get(name)!r}: write it as "
              f"'# {name} = {builtin.get(name)}'")

    # (b) Every setting, exactly once, and no others.
    rc, listed = help_settings()
    check("vitrined --help lists settings", rc == 0 and len(listed) > 10, f"rc={rc} {listed}")
    check("--help and --print-config know the same settings", set(listed) == set(builtin),
          f"help only: {sorted(set(listed) - set(builtin))}, "
          f"print-config only: {sorted(set(builtin) - set(listed))}")
    for name in listed:
        check(f"example lists '{name}'", name in names, f"add '# {name} = "
              f"{builtin.get(name, '')}' with a comment to deploy/vitrined.conf")
    unknown = sorted(set(names) - set(listed))
    check("example names no unknown setting", not unknown, unknown)
    dup = sorted({n for n in names if names.count(n) > 1})
    check("example lists each setting once", not dup, dup)

    # Production-minded: behind the proxy on loopback, the store where systemd puts it.
    host, _, port = as_is.get("listen", "").rpartition(":")
    check("example listens on loopback (nginx in front)", host.startswith("127."),
          as_is.get("listen"))
    check("example keeps the token out of the file", "token" not in active or not
          active["token"], "use VITRINED_TOKEN in /etc/vitrine/vitrined.env")
    return builtin, as_is
