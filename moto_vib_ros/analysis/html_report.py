"""A self-contained HTML page beside each Markdown report: the same text, tables and figures, the figures
embedded as base64 PNG, so that one file can be mailed, archived or opened without its folder.

The Markdown is rendered by Python-Markdown (its ``tables`` extension); a figure is embedded when the
report names a PNG of its own folder.
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

STYLE = """body{font-family:system-ui,sans-serif;max-width:72rem;margin:2rem auto;padding:0 1rem;color:#222}
table{border-collapse:collapse;margin:1rem 0}th,td{border:1px solid #bbb;padding:.25rem .6rem;text-align:left}
th{background:#f0f0f0}img{max-width:100%;height:auto;display:block;margin:1rem 0}code{background:#f4f4f4}"""
_IMG = re.compile(r'<img alt="([^"]*)" src="([^"<>]+\.png)"\s*/?>')


def markdown_to_html(text: str, folder: Path, title: str) -> str:
    """The page of ``text`` (Markdown), its images read from ``folder`` and embedded."""
    import markdown

    body = markdown.markdown(text, extensions=["tables"], output_format="html")

    def embed(m: re.Match[str]) -> str:
        png = folder / html.unescape(m.group(2))
        if png.parent.resolve() != folder.resolve() or not png.is_file():
            return m.group(0)  # not one of the report's own figures: left as the Markdown names it
        data = base64.b64encode(png.read_bytes()).decode("ascii")
        return f'<img alt="{m.group(1)}" src="data:image/png;base64,{data}">'

    body = _IMG.sub(embed, body)
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
            f"<style>{STYLE}</style></head>\n<body>\n{body}\n</body></html>\n")


def write_html_report(markdown_path: Path, title: str) -> Path:
    """``report.html`` beside ``markdown_path`` (``report.md``), with the figures of its folder embedded."""
    out = markdown_path.with_suffix(".html")
    out.write_text(markdown_to_html(markdown_path.read_text(), markdown_path.parent, title), encoding="utf-8")
    return out
