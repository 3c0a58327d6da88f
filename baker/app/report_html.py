"""The batch report as one page a person looks at: ``batch_report.html`` beside
``batch_report.json`` (and ``<asset>_report.html`` for ``crackbake bake --report``).

A pure function of the report's rows (:func:`report_page`): inline CSS, a few lines of
inline JS to sort the jobs, images as relative files (``batch_report_files/…``, written
by :mod:`.batch`) — nothing from the network, so the page opens from disk and a CI run
can upload the folder.  Per job: the lit preview, thumbnails of the crack mask, normal,
height and base colour maps, the crack statistics, the timings per stage (a bar each),
where and how long it ran, the repairs and warnings.  Failed jobs come first, each with
its one-line error; the others are grouped by preset, then asset, and can be re-sorted
by preset, asset, time or crack length.
"""

from __future__ import annotations

import json
from html import escape

#: Report images of a job, in the order shown (``preview`` first).
IMAGE_NAMES = ("preview", "mask", "normal", "height", "base_color")
_CAPTIONS = {"mask": "crack mask", "normal": "normal", "height": "height",
             "base_color": "base colour"}

_CSS = """
body{font:14px/1.4 system-ui,sans-serif;margin:1.5em;background:#f4f4f2;color:#222}
h1{font-size:1.4em;margin:0 0 .3em}h2{font-size:1.15em;margin:1.2em 0 .4em}
.summary span{margin-right:1.2em}.bad{color:#b00020}.ok{color:#1b6e20}.skip{color:#666}
.failed{background:#fff0f0;border:1px solid #e0b0b0;padding:.5em 1em;border-radius:6px}
.failed li{margin:.2em 0}.failed code{white-space:pre-wrap}
.controls{margin:.8em 0}.controls button{margin-right:.4em;padding:.2em .7em;cursor:pointer}
.job{background:#fff;border:1px solid #ddd;border-radius:6px;padding:.7em 1em;margin:.7em 0;
display:grid;grid-template-columns:auto 1fr;gap:.3em 1.4em}
.job h3{grid-column:1/3;margin:0;font-size:1.05em}.job h3 small{font-weight:normal;color:#666}
.imgs img{display:block;image-rendering:auto;border:1px solid #ccc;background:#888}
.thumbs{display:flex;gap:.4em;margin-top:.4em}.thumbs figure{margin:0;text-align:center}
.thumbs img{width:96px;height:96px}.thumbs figcaption{font-size:.8em;color:#555}
table{border-collapse:collapse;margin:.2em 0 .6em}td,th{padding:.05em .6em .05em 0;
text-align:left;vertical-align:top}th{font-weight:600;color:#444}
.bar{display:inline-block;height:.7em;background:#5b8def;vertical-align:middle}
.warn{color:#8a5a00}.none{color:#888}
"""

_JS = """
function sortJobs(key){
  const box=document.getElementById('jobs');
  const cards=Array.from(box.querySelectorAll('.job'));
  const num=(k)=>k==='seconds'||k==='length';
  cards.sort(function(a,b){
    const x=a.dataset[key], y=b.dataset[key];
    if(num(key)) return parseFloat(y)-parseFloat(x);
    return x<y?-1:x>y?1:(a.dataset.asset<b.dataset.asset?-1:1);
  });
  cards.forEach(function(c){box.appendChild(c);});
  document.getElementById('sorted').textContent=key;
}
"""


def _fmt(v, digits: int = 3) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.{digits}g}" if abs(v) < 1e4 else f"{v:.0f}"
    return str(v)


def _stats_table(row: dict) -> str:
    st = row.get("stats") or {}
    share = st.get("t_junction_share")
    cells = [("crack events", st.get("events", row.get("crack_events"))),
             ("crack edges", st.get("crack_edges", row.get("crack_edges"))),
             ("crack length", st.get("crack_length")), ("cells", st.get("cells")),
             ("junctions", st.get("junctions")),
             ("T-junction share", None if share is None else f"{100 * share:.0f} %")]
    return "<table class=stats>" + "".join(
        f"<tr><th>{escape(k)}</th><td>{escape(_fmt(v))}</td></tr>" for k, v in cells) + "</table>"


def _timings(row: dict) -> str:
    t = {k: float(v) for k, v in (row.get("timings") or {}).items()}
    if not t:
        return "<p class=none>no stage timings (skipped before this report existed)</p>"
    top = max(max(t.values()), 1e-9)
    rows = "".join(f"<tr><th>{escape(k)}</th><td>{v:.2f} s</td><td><span class=bar "
                   f"style='width:{max(1, round(120 * v / top))}px'></span></td></tr>"
                   for k, v in t.items())
    return f"<table class=timings>{rows}</table>"


def _where(row: dict) -> str:
    w = row.get("where") or {}
    place = escape(str(w.get("worker", "–")))
    host = escape(str(w.get("host", "–")))
    return (f"<p>ran on <b>{place}</b> (host {host}) in {float(row.get('seconds') or 0):.2f} s"
            + (" — this run checked it and kept it" if row["status"] == "skipped" else "")
            + "</p>")


def _problems(row: dict) -> str:
    reps = {k: v for k, v in (row.get("repairs") or {}).items() if v}
    warns = row.get("warnings") or []
    out = "<p><b>repairs:</b> " + (", ".join(f"{escape(str(k))} {escape(str(v))}"
                                            for k, v in sorted(reps.items()))
                                  if reps else "<span class=none>none</span>") + "</p>"
    out += "<p><b>warnings:</b> " + ("<ul>" + "".join(f"<li class=warn>{escape(str(w))}</li>"
                                                      for w in warns) + "</ul>"
                                     if warns else "<span class=none>none</span></p>")
    return out


def _images(row: dict) -> str:
    imgs = row.get("images") or {}
    out = ""
    if "preview" in imgs:
        out += f"<img src='{escape(imgs['preview'])}' alt='lit preview' height=192>"
    thumbs = [n for n in IMAGE_NAMES[1:] if n in imgs]
    if thumbs:
        out += "<div class=thumbs>" + "".join(
            f"<figure><img src='{escape(imgs[n])}' alt='{_CAPTIONS[n]}'>"
            f"<figcaption>{_CAPTIONS[n]}</figcaption></figure>" for n in thumbs) + "</div>"
    return out or "<p class=none>no images</p>"


def _card(row: dict) -> str:
    st = row.get("stats") or {}
    status = row["status"]
    cls = {"baked": "ok", "skipped": "skip"}.get(status, "bad")
    data = (f"data-preset='{escape(row['preset'])}' data-asset='{escape(row['asset'])}' "
            f"data-status='{escape(status)}' data-seconds='{float(row.get('seconds') or 0)}' "
            f"data-length='{float(st.get('crack_length') or 0)}'")
    head = (f"<h3>{escape(row['preset'])} / {escape(row['asset'])} <small class={cls}>"
            f"{escape(status)}</small> <small>seed {escape(str(row.get('seed')))} · "
            f"{escape(row['dest'])}</small></h3>")
    if status not in ("baked", "skipped"):
        body = f"<p class=bad>{escape(str(row.get('error')))}</p>"
        return f"<div class=job {data}>{head}<div>{body}</div></div>"
    left = f"<div class=imgs>{_images(row)}</div>"
    right = f"<div>{_stats_table(row)}{_where(row)}{_timings(row)}{_problems(row)}</div>"
    return f"<div class=job {data}>{head}{left}{right}</div>"


def report_page(doc: dict, *, title: str) -> str:
    """The HTML page of a report document (the dict written as ``batch_report.json``;
    image paths in each row's ``images`` are relative to the page)."""
    rows = list(doc.get("jobs", []))
    failed = [r for r in rows if r["status"] not in ("baked", "skipped")]
    good = sorted((r for r in rows if r["status"] in ("baked", "skipped")),
                  key=lambda r: (r["preset"], r["asset"]))
    counts = {s: sum(r["status"] == s for r in rows) for s in ("baked", "skipped")}
    parts = [f"<!DOCTYPE html><html lang=en><head><meta charset=utf-8>"
             f"<title>{escape(title)}</title><style>{_CSS}</style></head><body>",
             f"<h1>{escape(title)}</h1><p class=summary><span class=ok>{counts['baked']} "
             f"baked</span><span class=skip>{counts['skipped']} up to date</span><span "
             f"class={'bad' if failed else 'ok'}>{len(failed)} failed</span><span>ran on: "
             f"{escape(str(doc.get('where', 'local')))}</span><span>crackbake "
             f"{escape(str(doc.get('tool_version', '')))}</span></p>"]
    if failed:
        parts.append("<h2 class=bad>Failed</h2><ul class=failed>" + "".join(
            f"<li><b>{escape(r['preset'])} / {escape(r['asset'])}</b>"
            + (f" ({escape(str(r['input']))})" if r.get("input") else "")
            + f": <code>{escape(str(r.get('error')))}</code></li>" for r in failed) + "</ul>")
    parts.append("<h2>Jobs</h2><div class=controls>sort by: "
                 + "".join(f"<button type=button onclick=\"sortJobs('{k}')\">{label}</button>"
                           for k, label in (("preset", "preset"), ("asset", "asset"),
                                            ("status", "status"), ("seconds", "time"),
                                            ("length", "crack length")))
                 + " <small>(now: <span id=sorted>preset</span>)</small></div>")
    parts.append("<div id=jobs>" + "".join(_card(r) for r in failed + good) + "</div>")
    summary = {k: doc.get(k) for k in ("baked", "skipped", "failed", "manifest", "out")}
    parts.append(f"<script>{_JS}</script><script type='application/json' id=summary>"
                 f"{escape(json.dumps(summary, sort_keys=True), quote=False)}</script>")
    parts.append("</body></html>\n")
    return "".join(parts)


def write_bake_report(baked, written, out_dir, *, seconds: float):
    """``crackbake bake --report``: the same page for one asset, ``<out>/<asset>_report.html``
    with its images in ``<out>/<asset>_report_files/``; returns the page's path."""
    import tempfile
    from pathlib import Path

    from baker.formats.atomic import write_bytes, write_text

    from .api import tool_version
    from .batch_job import crack_stats, report_images, where

    out_dir = Path(out_dir)
    name = baked.name
    folder = out_dir / f"{name}_report_files"
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="crackbake-report-") as tmp:
        images = report_images(baked, written.package, next(iter(written.assets.values()), None),
                               Path(tmp))
    for k, data in images.items():
        write_bytes(folder / f"{k}.png", data)
    res = baked.result
    stats = crack_stats(res)
    row = {"asset": name, "preset": baked.preset.name, "status": "baked", "error": None,
           "seed": baked.seed, "input": None,
           "dest": written.folder.relative_to(out_dir.resolve()).as_posix()
           if written.folder.is_relative_to(out_dir.resolve()) else str(written.folder),
           "seconds": seconds, "stats": stats, "warnings": list(res.warnings),
           "repairs": dict(res.repairs), "timings": {k: round(v, 4) for k, v in
                                                     res.timings.items()},
           "where": where(), "images": {k: f"{folder.name}/{k}.png" for k in images}}
    doc = {"jobs": [row], "baked": 1, "skipped": 0, "failed": 0, "where": "local",
           "tool_version": tool_version()}
    page = out_dir / f"{name}_report.html"
    write_text(page, report_page(doc, title=f"crackbake bake: {name} ({baked.preset.name})"))
    return page
