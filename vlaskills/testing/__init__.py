"""Test support that ships with the package (the tests and ``vlaskills bench`` use it).

- :mod:`.signature_graphs`: small ONNX graphs with the real exports' signatures
  (YOLO, Grounding DINO, SAM, CLIP) and outputs computable by hand, standing in for
  weights that cannot be downloaded here.

Nothing in the skills, the perception core, the plugins or the faces imports it.
"""
