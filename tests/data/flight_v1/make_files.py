"""Writes the FlightDynamics files of layout 1 (commit 84c22ba) in this folder and
the predictions the old code made with them (``expected.npz``).

Run it with the OLD sources on the path, e.g.::

    mkdir /tmp/old && git archive 84c22ba | tar -x -C /tmp/old
    cd /tmp/old && PYTHONPATH=$PWD python <this file> <this folder>
"""

import sys
from pathlib import Path

import numpy as np

from ds.flight import FlightDynamics
from ds.throws import make_dataset
from probmp import io

out = Path(sys.argv[1])
_, train = make_dataset("hammer", 4, duration=0.9, random_state=0)
test, _ = make_dataset("hammer", 2, duration=0.9, random_state=1)
states = np.array([th.state[i] for th in test for i in (20, 40)])
expected = {"states": states}
for name, options in [("ballistic", None), ("drag", None), ("gmr", {"n_components": 3}),
                      ("esn", {"n_reservoir": 30}), ("lwpr", {"max_samples": 60, "n_epochs": 1, "init_D": 0.3, "w_gen": 0.05})]:
    model = FlightDynamics(name, options, random_state=0).fit(train)
    io.save(model, out / f"flight_{name}.npz")
    expected[f"{name}/rollout"] = model.predict_trajectory(states, 0.3, 0.025)[1]
    expected[f"{name}/rollout_one"] = model.predict_trajectory(states[0], 0.3, 0.025, method="ab2")[1]
    expected[f"{name}/linearize_F"] = model.linearize(states[1], 1 / 120)[1]
np.savez(out / "expected.npz", **expected)
