"""Fig. 9: the KUKA LWR 4+ (with a three-finger hand) catching the half-full bottle (report Sec. 1.2.3).

The same closed loop and snapshot as Fig. 8 (``figures/fig08_catch_icub.py``) on the LWR.

Usage: ``python figures/fig09_catch_lwr.py [--out DIR]`` (``PROBMP_QUICK=1``: smaller models).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

_spec = importlib.util.spec_from_file_location("fig08", Path(__file__).with_name("fig08_catch_icub.py"))
_fig08 = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_fig08)


def main(argv=None):
    _fig08.main(argv, robot="kuka_lwr4", objects=("bottle_half",), number=9, name="fig09_catch_lwr")


if __name__ == "__main__":
    main()
