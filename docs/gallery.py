"""Make the pictures of the README and docs/ from fresh runs: ``python docs/gallery.py [--out docs]``.

- ``dstar-case-06.png``, ``mappohr-case-06.png``: the path plots of airport-test's case 06;
- ``mappohr-case-06.gif``: that case animated;
- ``pp-lax-32.png``, ``pp-lax-32-frame.png``: prioritized planning with 32 aircraft on LAX, its
  path plot and one frame of its animation (``env.render()`` draws the same frames);
- ``viewer.png``: ``mappohr view``'s page in headless Chromium (skipped, saying so, without one).

It takes a few minutes; the pictures are written as they are made.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from PIL import Image

from mappohr import plots
from mappohr.evaluate import evaluate


def airport_test(out: Path, runs: Path) -> None:
    """D* Lite and the shipped MAPPOHR policy on case 06 of airport-test, as the demo draws it."""
    for controller in ("dstar", "mappohr"):
        evaluate(controller, "airport-test").write(runs / controller)
        cases, base = plots.load_trajectories(runs / controller / "trajectories.json")
        print(plots.plot_case(cases[6], base, out / f"{controller}-case-06.png"))
        if controller == "mappohr":
            print(plots.animate_case(cases[6], base, out / "mappohr-case-06.gif"))


def many_aircraft(out: Path, runs: Path, tick: int = 150) -> None:
    """Prioritized planning (SIPP) with 32 aircraft on LAX: the path plot and the frame at ``tick``."""
    evaluate("pp", "lax-32", time_limit=20).write(runs / "pp")
    cases, base = plots.load_trajectories(runs / "pp" / "trajectories.json")
    print(plots.plot_case(cases[0], base, out / "pp-lax-32.png"))
    stage = plots.case_stage(cases[0], base)
    _, snapshot = plots.case_snapshots(cases[0])
    stage.draw(snapshot(tick))
    Image.fromarray(stage.rgb()).save(out / "pp-lax-32-frame.png")
    stage.close()
    print(out / "pp-lax-32-frame.png")


def viewer_page(out: Path, runs: Path) -> None:
    """``mappohr view``'s page of the first lax-8 case solved by ``pp``, at tick 130, agent 4 selected."""
    from mappohr.scenario import load_cases
    from mappohr.viewer import screenshot, write_viewer

    evaluate("pp", load_cases("lax-8")[:1]).write(runs / "lax-8-pp")
    page = write_viewer(runs / "lax-8-pp" / "trajectories.json")
    try:
        print(screenshot(page, out / "viewer.png", tick=130, size=(1280, 720), agent=4))
    except RuntimeError as err:  # no Chromium here
        print(f"viewer.png not made: {err}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=Path(__file__).parent, type=Path, help="folder for the pictures (docs/)")
    out = parser.parse_args().out
    with tempfile.TemporaryDirectory() as folder:
        runs = Path(folder)
        airport_test(out, runs)
        many_aircraft(out, runs)
        viewer_page(out, runs)


if __name__ == "__main__":
    main()
