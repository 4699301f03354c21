"""mkdocs hook: copy KaTeX from ``docs/node_modules`` (installed by npm, never committed) into the site.

Math is written as ``$...$`` / ``$$...$$``; pymdownx.arithmatex marks it up and KaTeX's
auto-render draws it in the browser from these local files, so the site renders with no
network.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from mkdocs.exceptions import PluginError

KATEX = Path(__file__).resolve().parent.parent / "node_modules" / "katex" / "dist"
FILES = ("katex.min.js", "katex.min.css", "contrib/auto-render.min.js", "fonts")


def on_post_build(config, **kwargs) -> None:
    if not KATEX.is_dir():
        raise PluginError(f"KaTeX not found at {KATEX}: run 'npm ci --prefix docs' first")
    target = Path(config["site_dir"]) / "assets" / "katex"
    for name in FILES:
        source, dest = KATEX / name, target / name
        dest.parent.mkdir(parents=True, exist_ok=True)
        if source.is_dir():
            shutil.copytree(source, dest, dirs_exist_ok=True)
        else:
            shutil.copy2(source, dest)
