"""Packaged scenarios shortened for the tests (their runs are seconds long, the tests' are not)."""

import tomllib

from flexspace.io import scenario


def shortened_data(name, duration, **integrator):
    """(the packaged scenario ``name``, its data with ``duration`` s and ``integrator`` keys set)."""
    sc = scenario.load_scenario(name)
    data = tomllib.loads(sc.text)
    data["duration"] = duration
    data.setdefault("integrator", {}).update(integrator)
    if "trajectory" in data.get("inputs", {}):
        data["inputs"]["trajectory"]["duration"] = duration
    return sc, data


def shortened(name, duration, **integrator):
    """The packaged scenario ``name`` run for ``duration`` s."""
    sc, data = shortened_data(name, duration, **integrator)
    return scenario.scenario_from_dict(data, f"{name} (shortened)", sc.text)
