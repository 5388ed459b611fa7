"""The docs site: it builds with ``mkdocs build --strict`` (a broken link, anchor or API reference fails), every
module of the package has its API reference entry, and no file cites a document that is not in the repository."""

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def modules() -> set[str]:
    out = set()
    for path in (ROOT / "ood_bench").rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__main__":
            continue
        out.add(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return out


def test_every_module_has_an_api_reference_entry():
    documented = set()
    for page in (ROOT / "docs" / "reference").glob("*.md"):
        documented |= set(re.findall(r"^::: (\S+)", page.read_text(), re.M))
    # a page on a sub-package documents its modules (results, report, cli: one page each)
    covered = {m for m in modules() if any(m == d or m.startswith(d + ".") for d in documented)}
    packages = {m for m in modules() if (ROOT / Path(*m.split(".")) / "__init__.py").exists()}
    assert documented <= modules(), f"reference entries for modules that do not exist: {documented - modules()}"
    assert modules() - packages - covered == set()


def test_no_file_cites_a_document_outside_the_repository():
    tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    cited = re.compile(r"\.\./shared/reference|\.\./shared/DESIGN|DESIGN\.md|simpler_facts\.md")
    offenders = [f for f in tracked if f.endswith((".py", ".md", ".yaml", ".csv", ".toml")) and f != "tests/test_docs.py"
                 and (ROOT / f).is_file() and cited.search((ROOT / f).read_text(errors="replace"))]
    assert not offenders, offenders


def test_the_site_builds_strictly(tmp_path):
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    # not -q: quiet mode drops the warnings, and strict mode then has none to fail on
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(tmp_path / "site")],
                          cwd=ROOT, capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert (tmp_path / "site" / "index.html").is_file() and (tmp_path / "site" / "reference" / "sim" / "index.html").is_file()
