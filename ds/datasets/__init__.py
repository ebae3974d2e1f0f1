"""Handwriting demonstrations: the LASA loader, probmp's embedded stand-in, and the choice.

- :func:`load_lasa` reads the LASA handwriting dataset (never bundled: its licence
  forbids redistribution; see :mod:`ds.datasets.lasa` for where the files are looked up).
- :func:`load_embedded` generates probmp's own handwriting-like demonstrations in the
  same layout (:mod:`ds.datasets.embedded`).
- :func:`handwriting_data` picks LASA where found and the embedded set otherwise
  (an error where ``PROBMP_REQUIRE_DATA`` asks for the real data).
"""

from ds.datasets.embedded import embedded_names, load_embedded
from ds.datasets.handwriting import HandwritingData, LasaDataRequiredError, data_required, handwriting_data
from ds.datasets.lasa import LasaShape, find_lasa_file, lasa_names, load_lasa

__all__ = ["LasaShape", "lasa_names", "load_lasa", "find_lasa_file", "embedded_names", "load_embedded",
           "HandwritingData", "LasaDataRequiredError", "data_required", "handwriting_data"]
