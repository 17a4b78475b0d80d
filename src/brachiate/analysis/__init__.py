"""What a run shows: its tables read back, statistics, figures, animations, claims and the HTML report.

- `data`: a run folder read back (`load_run`), the best brachiator re-simulated;
- `geometry`: where the hands, shoulder and hip are (docs/model.md, Coordinates), for drawing;
- `stats`: correlations with p-values and bootstrap intervals;
- `figures`: the paper's figures 2-6 and the history, drawn from the tables (matplotlib: `brachiate figures`);
- `charts`: the same figures as data, which report.html draws as SVG;
- `animation`: the best brachiator as a GIF (and an MP4 when ffmpeg is there);
- `claims`: the paper's claims (docs/model.md, What the paper reports), measured, with a computed verdict;
- `report`: the report folder and its self-contained report.html (imported when `write_report` is first asked for);
- `linked`: the linked scatter of every brachiator (report.html, notebooks, `brachiate explore`);
- `explore`: `brachiate explore`, the local web app (the `explore` extra).
"""

from .data import RunData, load_run


def __getattr__(name: str):
    """`write_report`, imported when it is first asked for: the report's claims bring in scipy.stats (and a
    figure without a chart, matplotlib), which a reader of the run (`brachiate explore`, a notebook) does not
    need."""
    if name == "write_report":
        from .report import write_report

        return write_report
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["RunData", "load_run", "write_report"]
