"""File formats: scenario files, shared JSON/YAML reading and the strict number reader.

:mod:`safeplan.io.files` parses every input file (size, nesting, duplicate keys, one
YAML number rule through :mod:`safeplan.io.yaml_`); :mod:`safeplan.io.values` reads the
numbers in them. Both import only :mod:`safeplan.errors` and :mod:`safeplan.tolerances`,
so every stage may use them; :mod:`safeplan.io.scenario` sits after the pose stage.
"""
