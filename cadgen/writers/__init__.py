"""One module per output of ``cadgen build``; :func:`cadgen.outputs.build_outputs` composes them.

* :mod:`.bom`: ``bom.csv`` (stock by catalogue id, laser parts by sheet);
* :mod:`.step`: ``assembly.step`` (named, coloured tree: automaton > limb > module > part);
* :mod:`.laser`: ``parts/*.dxf`` and the nested ``sheets/*.dxf`` + ``.png`` (with :mod:`.dxf`);
* :mod:`.viewer`: ``assembly.glb`` and the self-contained ``viewer.html``;
* :mod:`.pictures`: ``assembly.png``, ``preview.gif`` (:mod:`.preview`) and ``fidelity/*.png``;
* :mod:`.report`: ``report.md``.

Each writer takes the typed mechanism (or what was made from it) and a path, and writes only there.
"""


def part_file_name(pid: str) -> str:
    """A part id as a file name (``left_leg/m1/B`` -> ``left_leg_m1_B``)."""
    return pid.replace("/", "_")
