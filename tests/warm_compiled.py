"""Fill numba's cache before the test workers start: ``python tests/warm_compiled.py PART``.

On a fresh clone every compiled function is compiled by whichever process calls it first: a
test worker, or a command a test runs in a subprocess, often several at once, each for itself
(on 2 cores about 80 s of the suite's time). conftest.py runs the two parts side by side, one
per core, before the workers start; each then loads the functions from the cache (a few ms
each). The parts split the compiled code about evenly: the space-time searches, then the rest.
"""

import sys


def searches() -> None:
    """Space-time A* (one agent, a pair) and SIPP: what cbs, pp, lacam and rhcr search with."""
    from mappohr.planning import sipp, spacetime

    spacetime.load_compiled_code()
    sipp.load_compiled_code()


def the_rest() -> None:
    """The environment (ticks, risk probes, observation, rules, rewards), A*, D* Lite, the case
    generator and footprint PIBT with the online controller's look-ahead: one short episode each."""
    from mappohr.cases import generate_cases
    from mappohr.evaluate import evaluate
    from mappohr.maps import load_map

    cases = generate_cases(load_map("airport"), 2, 1, 0.5, seed=0, min_length=10)
    for controller in ("dstar", "rules", "pibt"):
        evaluate(controller, cases)


PARTS = {"searches": searches, "rest": the_rest}

if __name__ == "__main__":
    PARTS[sys.argv[1]]()
