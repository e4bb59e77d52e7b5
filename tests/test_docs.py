"""The documentation: the site builds strictly, its generated tables and help texts are the
code's, the README stays short, and every shell command of the README and the getting-started
page is run by a test, as a user types it."""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import CONFIGS, ROOT, free_port
from tests.support.docs import DOCS, GENERATORS, blocks, pages, shell_commands

README = ROOT / "README.md"
GETTING_STARTED = DOCS / "getting-started.md"
BIN = Path(sys.executable).parent  # the venv's bin: robotd, robotctl, mkdocs
HANG = 300  # s: a guard against a hang, never a timing


# ------------------------------------------------------------------ generated parts

# where each generated block must be (a table the code makes, on the page that documents it)
EXPECTED_BLOCKS = {
    "reference/config.md": {"config-reference"},
    "reference/limits.md": {"limits"},
    "reference/control-socket.md": {"socket-commands"},
    "reference/choreography.md": {"choreography-reference"},
    "reference/cli.md": {name for name in GENERATORS if name.startswith("help ")},
}


def test_every_generated_table_is_on_its_page():
    found = {p.relative_to(DOCS).as_posix(): {n for n, _ in blocks(p)} for p in pages()}
    for page, names in EXPECTED_BLOCKS.items():
        assert names <= found.get(page, set()), (page, names - found.get(page, set()))
    unknown = {n for names in found.values() for n in names} - set(GENERATORS)
    assert not unknown, f"generated blocks nothing generates: {unknown}"


@pytest.mark.parametrize("page", sorted(EXPECTED_BLOCKS))
def test_generated_tables_are_current(page):
    """A table or help text on a docs page is what the code makes now (regenerate every block
    with `.venv/bin/python -m tests.support.docs`)."""
    for name, body in blocks(DOCS / page):
        assert body == GENERATORS[name](), (
            f"{page}: the block {name!r} is not current; regenerate it with "
            "`.venv/bin/python -m tests.support.docs`")


# ------------------------------------------------------------------ README

def test_readme_is_at_most_300_lines():
    assert len(README.read_text().splitlines()) <= 300


def _nav_pages() -> set[str]:
    """Every page the site's navigation lists (mkdocs.yml), present in this tree or not."""
    text = (ROOT / "mkdocs.yml").read_text()
    return set(re.findall(r":\s*([\w/.-]+\.md)\s*$", text, re.M))


def test_readme_links_resolve():
    """Every relative link of the README names a file of the repository, or a page of the
    site's navigation (pages written in parallel land with it)."""
    nav = {f"docs/{p}" for p in _nav_pages()}
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", README.read_text()):
        if "://" in target:
            continue
        assert (ROOT / target).exists() or target in nav, target


def test_readme_has_no_history_or_issue_numbers():
    text = README.read_text()
    assert not re.search(r"\bissue\s*\d+|#\d{2,}\b|\bbefore this\b|what changed", text, re.I)
    assert "../" + "shared" not in text  # (spelt apart: no tracked file names that path)


def test_readme_headline_figures_are_the_results_pages():
    """The README's one measurement table repeats rows of the physics proof with the same values
    (no figure in two places with two values)."""
    readme = README.read_text().split("## Measured", 1)[1].split("\n## ", 1)[0]
    proof = (DOCS / "results" / "physics.md").read_text().split("## In physics", 1)[1]
    rows = [r for r in readme.splitlines() if r.startswith("| op3_") or r.startswith("| human34_")
            or r.startswith("| poppy_")]
    assert rows, "the README's headline table has no rows"
    for row in rows:
        name, *cells = [c.strip() for c in row.strip("|").split("|")]
        source = next((r for r in proof.splitlines() if r.startswith(f"| {name} |")), None)
        assert source is not None, name
        source_cells = [c.strip() for c in source.strip("|").split("|")]
        for cell in cells:
            assert cell in source_cells, (name, cell, source_cells)


# ------------------------------------------------------------------ the site

def _make(*args: str, stamp: str) -> subprocess.CompletedProcess:
    """`make ARGS` with the venv this suite runs in, its install stamp taken as up to date (the
    venv is installed: it is running this test)."""
    return subprocess.run(["make", "--no-print-directory", "-o", stamp, f"BIN={BIN}", *args],
                          cwd=ROOT, capture_output=True, text=True, timeout=HANG)


@pytest.fixture(scope="module")
def built_site(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    """The site as `make docs` builds it, into a temporary directory."""
    site = tmp_path_factory.mktemp("docs") / "site"
    return site, _make("docs", f"SITE={site}", stamp=".venv/.installed-docs")


@pytest.mark.slow
def test_make_docs_builds_the_site_strictly(built_site):
    """`make docs` = `mkdocs build --strict`: no broken link, no missing page, no warning."""
    site, out = built_site
    assert out.returncode == 0, out.stdout + out.stderr
    assert "--strict" in out.stdout and "WARNING" not in out.stderr, out.stderr
    for page in pages():
        rel = page.relative_to(DOCS).with_suffix(".html")
        assert (site / rel).is_file(), rel
    assert (site / "studio_op3_reach.png").is_file()
    assert not (site / "hooks.py").exists()
    solver = (site / "concepts" / "solver.html").read_text()
    assert solver.count('class="arithmatex"') >= 10  # the equations are there for MathJax


@pytest.mark.slow
def test_the_site_in_a_browser(built_site, chromium):
    """The built site served over HTTP and opened in Debian's chromium (headless): the home
    page's navigation has every section, its picture loads, and a link leads to its page."""
    from selenium.webdriver.common.by import By

    site, out = built_site
    assert out.returncode == 0, out.stderr
    port = free_port()
    server = subprocess.Popen([sys.executable, "-m", "http.server", str(port), "--bind",
                               "127.0.0.1", "--directory", str(site)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    driver = chromium  # tests/conftest.py: the session's browser (skips without chromium)
    driver.set_window_size(1200, 900)
    try:
        base = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + HANG
        while True:  # the server is up when it answers
            try:
                urllib.request.urlopen(f"{base}/index.html", timeout=10).close()
                break
            except OSError:
                assert time.monotonic() < deadline, "the site's server never answered"
                time.sleep(0.2)
        driver.get(f"{base}/index.html")
        assert driver.title.startswith("robotd")
        nav = driver.find_element(By.CSS_SELECTOR, "nav.md-nav--primary").get_attribute(
            "textContent")
        for section in ("Getting started", "Guides", "Reference", "Concepts", "Developer",
                        "Results"):
            assert section in nav, section
        picture = driver.find_element(By.CSS_SELECTOR, "article img")
        assert driver.execute_script("return arguments[0].complete && "
                                     "arguments[0].naturalWidth", picture) > 0
        driver.get(f"{base}/index.html")
        driver.find_element(By.CSS_SELECTOR, "article a[href='getting-started.html']").click()
        assert driver.current_url.endswith("/getting-started.html")
        assert driver.find_element(By.CSS_SELECTOR, "article h1").text == "Getting started"
    finally:
        server.terminate()
        server.wait(timeout=60)


def test_every_page_is_in_the_nav():
    listed = _nav_pages()
    for page in pages():
        assert page.relative_to(DOCS).as_posix() in listed, page


# ------------------------------------------------------------------ the documented commands

def _section_commands(page: Path, heading: str) -> list[str]:
    """The shell commands of one section of a page (none when the page has no such heading:
    the coverage test then names them)."""
    parts = page.read_text().split(heading, 1)
    return shell_commands(parts[1].split("\n## ", 1)[0]) if len(parts) == 2 else []


# Every command of a ```sh block of the README and the getting-started page, and the test here
# that runs it. The tests read the commands from the pages themselves.
RUN_BY = {
    "make demo": "test_make_demo",
    "make test": "test_make_test_is_lint_then_the_suite",
    "make docs": "test_make_docs_builds_the_site_strictly",
    **dict.fromkeys(_section_commands(README, "## Your robot in six commands"),
                    "test_readme_six_commands"),
    **dict.fromkeys(_section_commands(GETTING_STARTED, "## A first plan and its figures"),
                    "test_getting_started_first_plan"),
}


def test_every_documented_command_is_run_by_a_test():
    documented = set(shell_commands(README)) | set(shell_commands(GETTING_STARTED))
    assert documented == set(RUN_BY), (documented - set(RUN_BY), set(RUN_BY) - documented)
    here = Path(__file__).read_text()
    for test in set(RUN_BY.values()):
        assert f"\ndef {test}(" in here, test


def _recipe(target: str, stamp: str) -> list[str]:
    out = _make("-n", target, stamp=stamp)
    assert out.returncode == 0, out.stderr
    return [line.replace(f"{BIN}/", ".venv/bin/") for line in out.stdout.splitlines()]


def test_make_test_is_lint_then_the_suite():
    """`make test` is ruff on the code, then the whole pytest suite on every core, a file to a
    worker; run here for real, its pytest narrowed to one test (this test is part of the suite it
    runs)."""
    assert _recipe("test", ".venv/.installed-test") == [
        ".venv/bin/ruff check robotd tests benchmarks",
        ".venv/bin/python -m pytest -n auto --dist loadfile"]
    env = dict(os.environ, PYTEST_ADDOPTS="tests/test_docs.py -p no:cacheprovider "
                                          "-k test_readme_is_at_most_300_lines")
    out = subprocess.run(["make", "--no-print-directory", "-o", ".venv/.installed-test",
                          f"BIN={BIN}", "test"], cwd=ROOT, capture_output=True, text=True,
                         timeout=HANG, env=env)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "All checks passed!" in out.stdout and "1 passed" in out.stdout, out.stdout


@pytest.mark.slow
def test_make_demo(tmp_path):
    """`make demo`'s recipe, each part run as it is: the check of the default robot, the studio on
    the paper's Fig. 1 scene (its page served), then the daemon part (mock bus, daemon, live
    target, recording, clean stop, figures). The studio and the daemon run one after the other
    here, not side by side, so the suite's result does not hang on how loaded the machine is;
    the output directory and the studio's port are temporary (the suite writes nothing outside
    its temporary directories)."""
    recipe = _recipe("demo", ".venv/.installed-plot,studio")
    assert recipe == [".venv/bin/robotd check configs/human34.yaml",
                      ".venv/bin/python -m robotd.apps.demo"], recipe
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    check = subprocess.run([str(BIN / "robotd"), "check", "configs/human34.yaml"], cwd=ROOT,
                           capture_output=True, text=True, timeout=HANG, env=env)
    assert check.returncode == 0, check.stderr
    port = free_port()
    studio = subprocess.run(
        [sys.executable, "-c", "import urllib.request; from robotd.apps.demo import open_fig1; "
         f"s = open_fig1({port}); print(s.url); "
         "web = urllib.request.build_opener(urllib.request.HTTPCookieProcessor()); "
         "print(web.open(s.url, timeout=60).status); s.close()"],
        cwd=ROOT, capture_output=True, text=True, timeout=HANG, env=env)
    assert studio.returncode == 0, studio.stderr
    # the address with its token, as a browser opens it (it keeps the cookie the studio sets)
    assert re.search(rf"(^|\n)http://127\.0\.0\.1:{port}/\?token=\S+\n200\n", studio.stdout), \
        studio.stdout
    demo = subprocess.run(
        [sys.executable, "-c", "import sys; from robotd.apps.demo import main; "
         f"sys.exit(main(out={str(tmp_path / 'demo')!r}, studio=False))"],
        cwd=ROOT, capture_output=True, text=True, timeout=HANG, env=env,
        stdin=subprocess.DEVNULL)
    log = tmp_path / "demo" / "robotd.log"
    assert demo.returncode == 0, (demo.stdout + demo.stderr
                                  + (log.read_text() if log.exists() else ""))
    assert "robotd stopped cleanly (exit 0, torque off)" in demo.stdout
    plots = tmp_path / "demo" / "plots"
    assert (plots / "zmp.png").is_file() and (plots / "joints.png").is_file()
    assert (tmp_path / "demo" / "recording.npz").is_file()


def _shell(command: str, cwd: Path) -> subprocess.CompletedProcess:
    """A documented command line, as typed (`.venv/bin/` is this suite's venv)."""
    command = command.replace(".venv/bin/", f"{BIN}/")
    env = dict(os.environ, PATH=f"{BIN}:{os.environ['PATH']}", PYTHONUNBUFFERED="1")
    return subprocess.run(["bash", "-c", command], cwd=cwd, capture_output=True, text=True,
                          timeout=HANG, env=env)


@pytest.mark.slow
def test_getting_started_first_plan(tmp_path):
    """The page's plan, both ways, and its figures; the ZMP figure the page quotes is the one
    the plan gives."""
    (tmp_path / "configs").symlink_to(CONFIGS)
    for command in _section_commands(GETTING_STARTED, "## A first plan and its figures"):
        out = _shell(command, tmp_path)
        assert out.returncode == 0, (command, out.stderr)
    for mode in ("fast", "loose"):
        assert (tmp_path / "plots" / mode / "zmp.png").is_file()
    fast = np.load(tmp_path / "fast.npz")
    loose = np.load(tmp_path / "loose.npz")
    assert bool(fast["valid"].all()) and float(fast["zmp_margin"].min()) > 0
    quoted = re.search(r"throws it up to (\d+) mm outside", GETTING_STARTED.read_text())
    assert quoted, "the page no longer quotes how far outside the baseline's ZMP goes"
    assert round(-1000 * float(loose["zmp_margin"].min())) == int(quoted[1])


def _first_line(proc: subprocess.Popen, pattern: str) -> str:
    """The first line of a process's stdout that matches (hang guard only)."""
    deadline = time.monotonic() + HANG
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            raise AssertionError(f"exited ({proc.poll()}) before printing {pattern!r}")
        if re.search(pattern, line):
            return line.strip()
    raise AssertionError(f"no {pattern!r} line")


def _status(sock: Path) -> dict:
    with socket.socket(socket.AF_UNIX) as s:
        s.connect(str(sock))
        s.sendall(b'{"cmd": "status"}\n')
        return json.loads(s.makefile().readline())


def _stop(proc: subprocess.Popen) -> int:
    proc.send_signal(signal.SIGTERM)
    return proc.wait(timeout=HANG)


@pytest.mark.slow
def test_readme_six_commands(tmp_path):
    """"Your robot in six commands", each line as the README gives it, on a robot that is a mock
    bus (the config's port is the mock's pty; its socket and directories are temporary): check,
    scan, mockbus, simulate, studio (on a free port) and run, stopped as systemd stops it."""
    commands = _section_commands(README, "## Your robot in six commands")
    assert [c.split()[1] for c in commands] == ["check", "scan", "mockbus", "simulate", "studio",
                                                "run"]
    env = dict(os.environ, PATH=f"{BIN}:{os.environ['PATH']}", PYTHONUNBUFFERED="1")
    robot = subprocess.Popen([str(BIN / "robotd"), "mockbus", "--config",
                              str(CONFIGS / "op3.yaml")], stdout=subprocess.PIPE, text=True,
                             env=env)
    started: list[subprocess.Popen] = [robot]
    try:
        # the shipped OP3, its bus on the robot's pty, its socket and directories here (edited as
        # text: the file is YAML 1.2, where `off` is a string)
        config = (CONFIGS / "op3.yaml").read_text()
        assert "\n  port: /dev/ttyUSB0\n" in config and "\ncontrol:\n" in config
        config = config.replace("\n  port: /dev/ttyUSB0\n",
                                f"\n  port: {robot.stdout.readline().strip()}\n")
        control = (f"\ncontrol:\n  socket: {tmp_path / 'robotd.sock'}\n  files: "
                   f"{{choreographies: {tmp_path}, recordings: {tmp_path}}}\n")
        config = config.replace("\ncontrol:\n", control)
        (tmp_path / "my_robot.yaml").write_text(config)
        shutil.copy(CONFIGS / "choreography" / "op3_reach.yaml", tmp_path / "dance.yaml")
        for command in commands:
            args = command.split()
            assert args[0] == "robotd", command
            args[0] = str(BIN / "robotd")
            sub = args[1]
            if sub == "mockbus":
                mock = subprocess.Popen(args, stdout=subprocess.PIPE, text=True, env=env,
                                        cwd=tmp_path)
                started.append(mock)
                assert Path(mock.stdout.readline().strip()).exists()
                assert _stop(mock) in (0, -signal.SIGTERM)
            elif sub == "studio":
                port = free_port()
                studio = subprocess.Popen([*args, "--port", str(port)], stdout=subprocess.PIPE,
                                          text=True, env=env, cwd=tmp_path)
                started.append(studio)
                url = re.search(r"http://\S+", _first_line(studio, r"robotd studio: http"))[0]
                web = urllib.request.build_opener(urllib.request.HTTPCookieProcessor())
                with web.open(url, timeout=60) as page:  # as a browser: it keeps the cookie
                    assert page.status == 200
                assert _stop(studio) == 0
            elif sub == "run":
                daemon = subprocess.Popen(args, stdout=subprocess.PIPE,
                                          stderr=subprocess.STDOUT, text=True, env=env,
                                          cwd=tmp_path)
                started.append(daemon)
                sock = tmp_path / "robotd.sock"
                deadline = time.monotonic() + HANG
                state = None
                while state != "running" and time.monotonic() < deadline:
                    assert daemon.poll() is None, daemon.stdout.read()
                    with contextlib.suppress(FileNotFoundError, ConnectionRefusedError):
                        state = _status(sock).get("state")
                    time.sleep(0.1)
                assert state == "running"
                assert _stop(daemon) == 0, daemon.stdout.read()
            else:
                out = subprocess.run(args, capture_output=True, text=True, env=env,
                                     cwd=tmp_path, timeout=HANG)
                assert out.returncode == 0, (command, out.stdout, out.stderr)
                if sub == "simulate":
                    assert (tmp_path / "dance.npz").is_file()
                    assert "FELL" not in out.stdout
    finally:
        for proc in started:
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=60)


def _documented_keys(table: str) -> set[str]:
    """The keys of a Markdown table whose first column lists them in backticks."""
    keys = set()
    for row in table.splitlines():
        if row.startswith("| `"):
            keys |= set(re.findall(r"`([^`]+)`", row.split("|")[1]))
    return keys


def test_recording_format_lists_every_key(tmp_path):
    """The recording format page's first table has exactly the keys `robotd generate` writes."""
    out = subprocess.run([str(BIN / "robotd"), "generate", "configs/op3.yaml",
                          "configs/choreography/op3_reach.yaml", "-o", str(tmp_path / "r.npz"),
                          "--duration", "0.05"], cwd=ROOT, capture_output=True, text=True,
                         timeout=HANG)
    assert out.returncode == 0, out.stderr
    page = (DOCS / "reference" / "recording.md").read_text()
    generated = page.split("`robotd simulate` adds", 1)[0]
    with np.load(tmp_path / "r.npz") as rec:
        assert _documented_keys(generated) == set(rec.files)


@pytest.mark.slow
def test_recording_format_lists_every_simulate_key(tmp_path):
    """…and its second table the keys `robotd simulate` adds."""
    out = subprocess.run([str(BIN / "robotd"), "simulate", "configs/op3.yaml",
                          "configs/choreography/op3_reach.yaml", "-o", str(tmp_path / "s.npz"),
                          "--duration", "0.05", "--hold", "0"], cwd=ROOT, capture_output=True,
                         text=True, timeout=HANG)
    assert out.returncode == 0, out.stderr
    page = (DOCS / "reference" / "recording.md").read_text()
    plain, simulated = page.split("`robotd simulate` adds", 1)
    with np.load(tmp_path / "s.npz") as rec:
        assert _documented_keys(simulated) == set(rec.files) - _documented_keys(plain)
