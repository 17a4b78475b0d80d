"""The screenshots of docs/report.md: the main job's report and a small sweep's, in headless chromium.

    .venv/bin/python -m tools.screenshots [--out docs/images]

Runs the main job (`brachiate evolve --preset paper`, its report included) and a small sweep (the example
sweep's factors, docs/examples/sweep.toml, at 2 seeds and 30 x 12), reports it (`brachiate report SWEEP_DIR`),
opens both pages in Debian's chromium (/usr/bin/chromium, driven by Playwright) at 1280 px wide, and writes
the top of each page as a 256-colour PNG: report_main_job.png and report_sweep.png, and the main job's figures
with their captions, from the "Figures" heading down: report_figures.png; then `brachiate explore` on both, with
the main job's longest brachiators selected by a drag and the longest of them clicked in the list: explore_run.png
and explore_sweep.png. `--no-sweep`: the main job's pictures only. Takes a few minutes.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = Path("/usr/bin/chromium")
WIDTH = 1280
#: The most of each page shown [px]: its top, where the player or the groups' tables are.
HEIGHT = 1500
SWEEP = """preset = "default"
population = 30
generations = 12
[grid]
seed = [0, 1]
arm_length = [0.92, 1.37]
algorithm = ["paper", "nsga2"]
"""


def _cli() -> str:
    here = Path(sys.executable).with_name("brachiate")
    return str(here) if here.is_file() else "brachiate"


def shoot(page_file: Path, png: Path, *, play: bool = False, at: str | None = None, height: int = HEIGHT) -> None:
    """`height` px of `page_file` at `WIDTH` px, from its top or from the element `at` (a CSS selector), as a
    256-colour PNG."""
    from PIL import Image
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=["--no-sandbox", "--disable-gpu"])
        try:
            page = browser.new_context(viewport={"width": WIDTH, "height": HEIGHT}, bypass_csp=True).new_page()
            page.goto(page_file.resolve().as_uri())
            if play:  # a frame of the player mid-swing, not its first
                page.wait_for_function("window.brachiatePlayer !== undefined")
                page.eval_on_selector("#scrub", "e => { e.value = '60'; e.dispatchEvent(new Event('input')); }")
            top = 0
            if at is not None:
                page.set_viewport_size({"width": WIDTH, "height": height})
                top = page.eval_on_selector(at, "e => e.getBoundingClientRect().top + window.scrollY")
            page.screenshot(path=str(png), clip={"x": 0, "y": top, "width": WIDTH, "height": height}, full_page=True)
        finally:
            browser.close()
    Image.open(png).convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(png, optimize=True)


def explore_shots(run_dir: Path, sweep_dir: Path | None, out: Path) -> list[Path]:
    """docs/explore.md's pictures: `brachiate explore RUN_DIR` with its longest brachiator clicked, playing,
    and its nearest fixed point asked for (explore_run.png); the sweep's table (explore_sweep.png)."""
    from PIL import Image
    from playwright.sync_api import sync_playwright

    shots = []
    targets = [(run_dir, "explore_run.png")] + ([(sweep_dir, "explore_sweep.png")] if sweep_dir else [])
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=["--no-sandbox", "--disable-gpu"])
        try:
            for folder, name in targets:
                proc = subprocess.Popen([_cli(), "explore", str(folder)], stdout=subprocess.PIPE, text=True)
                try:
                    url = proc.stdout.readline().split()[1]
                    page = browser.new_context(viewport={"width": WIDTH, "height": HEIGHT}, bypass_csp=True).new_page()
                    page.goto(url)
                    if name == "explore_run.png":
                        page.wait_for_function("Object.keys(window.brachiateLinked.views).length === 1")
                        # a drag over the longest brachiators of (D, eta): their list; its first row, the longest
                        box = page.evaluate("""(() => {
                            const v = Object.values(window.brachiateLinked.views)[0], s = v.scatters()[0];
                            const d = v.data().points.distance.filter(Number.isFinite), top = Math.max(...d);
                            const b = s.svg.getBoundingClientRect();
                            return [b.left + s.X(0.6 * top), b.top + 20, b.left + s.X(1.02 * top), b.bottom - 40];
                        })()""")
                        page.mouse.move(box[0], box[1])
                        page.mouse.down()
                        page.mouse.move(box[2], box[3], steps=4)
                        page.mouse.up()
                        page.locator("table.bl-picked tbody tr").first.click()
                        page.wait_for_selector("canvas.bl-player")
                        page.eval_on_selector(".bl-scrub",
                                              "e => { e.value = '40'; e.dispatchEvent(new Event('input')); }")
                        page.click(".bl-fp-button")
                        page.wait_for_function("!document.querySelector('.bl-fp-out').textContent.includes('solving')",
                                               timeout=60000)
                    png = out / name
                    page.screenshot(path=str(png), full_page=True)
                    shots.append(png)
                finally:
                    proc.terminate()
                    proc.wait(timeout=30)
        finally:
            browser.close()
    for png in shots:
        Image.open(png).convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(png, optimize=True)
    return shots


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "images")
    ap.add_argument("--no-sweep", action="store_true", help="the main job's pictures only")
    args = ap.parse_args(argv)
    if not CHROMIUM.is_file():
        sys.exit(f"{CHROMIUM} is needed (apt-get install chromium)")
    from brachiate import sweep

    args.out.mkdir(parents=True, exist_ok=True)
    cli = _cli()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        subprocess.run([cli, "evolve", "--preset", "paper", "--out", str(tmp / "paper"), "--quiet"], check=True,
                       stdout=subprocess.DEVNULL)
        page = tmp / "paper" / "report" / "report.html"
        shoot(page, args.out / "report_main_job.png", play=True)
        shoot(page, args.out / "report_figures.png", at="h2:has(+ figure), h2 + figure", height=2400)
        if not args.no_sweep:
            (tmp / "sweep.toml").write_text(SWEEP)
            sweep.run(sweep.read_sweep(tmp / "sweep.toml"), tmp / "example")
            subprocess.run([cli, "report", str(tmp / "example")], check=True, stdout=subprocess.DEVNULL)
            shoot(tmp / "example" / "report" / "report.html", args.out / "report_sweep.png")
        explore_shots(tmp / "paper", None if args.no_sweep else tmp / "example", args.out)
    names = ["report_main_job.png", "report_figures.png", "explore_run.png"]
    for name in names + ([] if args.no_sweep else ["report_sweep.png", "explore_sweep.png"]):
        f = args.out / name
        print(f"{f}: {f.stat().st_size / 1024:.0f} KiB")


if __name__ == "__main__":
    main()
