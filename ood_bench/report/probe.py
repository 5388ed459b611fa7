"""The depth probe's results on the report's page (``ood-bench probe depth`` writes them: ``probe.json`` and
``figure.png`` in its ``--out`` folder).

A results root's probe folders are found by their ``probe.json`` (``<results>/<folder>/probe.json``), or named with
``ood-bench report --probe DIR``; each becomes one section of the page, its figure copied beside the page.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

RESULTS, FIGURE = "probe.json", "figure.png"


def probe_folders(results_root: Path, named=()) -> list[Path]:
    """The probe folders to show: those named, then those under the results root, each once."""
    found = [Path(p) for p in named] + sorted(p.parent for p in Path(results_root).glob(f"*/{RESULTS}"))
    return list(dict.fromkeys(p.resolve() for p in found if (p / RESULTS).is_file()))


def sections(folders: list[Path], out: Path) -> list[dict]:
    """One section per probe folder (its HTML, with the figure copied to ``out/probe/<k>/``)."""
    from ..revla.probe.page import section_html

    shown = []
    for k, folder in enumerate(folders):
        results = json.loads((folder / RESULTS).read_text())
        figure = None
        if (folder / FIGURE).is_file():
            target = out / "probe" / str(k) / FIGURE
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(folder / FIGURE, target)
            figure = target.relative_to(out).as_posix()
        shown.append(dict(folder=str(folder), html=section_html(results, figure)))
    return shown
