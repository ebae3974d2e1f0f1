"""Fig. 9: the KUKA LWR 4+ (with a three-finger hand) catching the half-full bottle (report Sec. 1.2.3).

The same closed loop and snapshot as Fig. 8 (``figures/fig08_catch_icub.py``) on the LWR.

Usage: ``python figures/fig09_catch_lwr.py [--out DIR]`` (``PROBMP_QUICK=1``: smaller models).
"""

from __future__ import annotations

import fig08_catch_icub


def main(argv=None):
    fig08_catch_icub.main(argv, robot="kuka_lwr4", objects=("bottle_half",), number=9, name="fig09_catch_lwr")


if __name__ == "__main__":
    main()
