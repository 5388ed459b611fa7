"""The results as a page people look at: ``ood-bench report``.

    runs      the records, each episode's outcome and media, each run's metadata (read from the run folders)
    figures   bar charts of the tables' cells with their 95% Wilson intervals (matplotlib)
    page      the static HTML page (Jinja2 template in templates/, CSS and JS inline) and its folder
    browser   headless Chromium over the DevTools protocol: load the page from disk with no network, read
              its DOM, use its filters, take a screenshot

The tables and their statistics come from ``ood_bench.results``; nothing is recomputed here.
"""

from .page import Report, build_report

__all__ = ["Report", "build_report"]
