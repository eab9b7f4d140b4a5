"""The report document: sections of text, figures and tables, written as Markdown and
as one self-contained HTML file (figures embedded as base64 PNG)."""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Section", "Report"]


@dataclass
class Section:
    title: str
    blocks: list = field(default_factory=list)

    def text(self, s: str) -> Section:
        self.blocks.append(("text", s.strip()))
        return self

    def figure(self, path: Path, caption: str) -> Section:
        self.blocks.append(("figure", Path(path).resolve(), caption))
        return self

    def table(self, headers: list[str], rows: list[list]) -> Section:
        self.blocks.append(("table", headers, rows))
        return self


def _fmt(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _inline_html(s: str) -> str:
    s = html.escape(s)
    s = re.sub(r"`([^`]+)`", r"<code>\1</code>", s)
    s = re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", s)
    return s


@dataclass
class Report:
    title: str
    intro: str = ""
    sections: list[Section] = field(default_factory=list)

    def add(self, s: Section) -> Section:
        self.sections.append(s)
        return s

    def markdown(self, base: Path) -> str:
        out = [f"# {self.title}", "", self.intro.strip(), ""]
        for sec in self.sections:
            out += [f"## {sec.title}", ""]
            for b in sec.blocks:
                if b[0] == "text":
                    out += [b[1], ""]
                elif b[0] == "figure":
                    rel = b[1].relative_to(Path(base).resolve())
                    out += [f"![{b[2]}]({rel.as_posix()})", "", f"*{b[2]}*", ""]
                else:
                    _, headers, rows = b
                    def cell(v) -> str:
                        return _fmt(v).replace("|", "\\|")

                    out.append("| " + " | ".join(cell(h) for h in headers) + " |")
                    out.append("|" + "---|" * len(headers))
                    out += ["| " + " | ".join(cell(v) for v in r) + " |" for r in rows]
                    out.append("")
        return "\n".join(out)

    def html(self, base: Path) -> str:
        css = ("body{font-family:system-ui,sans-serif;max-width:60rem;margin:2rem auto;"
               "padding:0 1rem;line-height:1.45;color:#222}table{border-collapse:collapse;"
               "margin:1rem 0;font-size:.9rem}td,th{border:1px solid #ccc;padding:.25rem .5rem}"
               "th{background:#f3f3f3}figure{margin:1rem 0}img{max-width:100%}"
               "figcaption{font-size:.9rem;color:#555}code{background:#f5f5f5;padding:0 .2rem}")
        parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>"
                 f"{html.escape(self.title)}</title><style>{css}</style></head><body>",
                 f"<h1>{html.escape(self.title)}</h1>"]
        parts += [f"<p>{_inline_html(p)}</p>" for p in self.intro.strip().split("\n\n") if p]
        for sec in self.sections:
            parts.append(f"<h2>{html.escape(sec.title)}</h2>")
            for b in sec.blocks:
                if b[0] == "text":
                    for para in b[1].split("\n\n"):
                        if para.lstrip().startswith("- "):
                            items = [i.strip()[2:] for i in para.strip().split("\n") if i.strip()]
                            parts.append("<ul>" + "".join(
                                f"<li>{_inline_html(i)}</li>" for i in items) + "</ul>")
                        else:
                            parts.append(f"<p>{_inline_html(para)}</p>")
                elif b[0] == "figure":
                    data = base64.b64encode(b[1].read_bytes()).decode()
                    parts.append(f"<figure><img alt='{html.escape(b[2])}' "
                                 f"src='data:image/png;base64,{data}'><figcaption>"
                                 f"{_inline_html(b[2])}</figcaption></figure>")
                else:
                    _, headers, rows = b
                    parts.append("<table><tr>" + "".join(
                        f"<th>{html.escape(h)}</th>" for h in headers) + "</tr>")
                    for r in rows:
                        parts.append("<tr>" + "".join(
                            f"<td>{html.escape(_fmt(v))}</td>" for v in r) + "</tr>")
                    parts.append("</table>")
        parts.append("</body></html>")
        return "\n".join(parts)

    def write(self, directory: Path) -> Path:
        directory = Path(directory)
        (directory / "report.md").write_text(self.markdown(directory))
        (directory / "report.html").write_text(self.html(directory))
        return directory / "report.md"
