"""mkdocs hook: fill the experiments page with the registry's table, so it never goes stale."""

from __future__ import annotations

MARKER = "<!-- experiments-table -->"


def on_page_markdown(markdown: str, page, config, files) -> str:
    if MARKER not in markdown:
        return markdown
    from sutton.experiments import all_experiments

    rows = ["| name | chapter | what it reproduces | seeds |", "|---|---|---|---|"]
    for e in all_experiments():
        rows.append(f"| `{e.name}` | {e.chapter} | **{e.title}**. {e.description} | {e.default_seeds} |")
    return markdown.replace(MARKER, "\n".join(rows))
