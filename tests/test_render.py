"""The offscreen renderer and the background job of the build."""

from __future__ import annotations

import numpy as np
import pytest

from cadgen.outputs import Background
from cadgen.render import Mesh, rasterize, render_png, view_basis
from cadgen_base.errors import CadgenError

_CUBE_T = np.array([[0, 1, 2], [0, 2, 3], [4, 6, 5], [4, 7, 6], [0, 5, 1], [0, 4, 5], [1, 6, 2], [1, 5, 6],
                    [2, 7, 3], [2, 6, 7], [3, 4, 0], [3, 7, 4]])


def cube(center, size: float = 10.0) -> np.ndarray:
    c = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
    return (c - 0.5) * size + np.asarray(center, float)


def test_view_basis_is_orthonormal_and_right_handed():
    b = view_basis(-50, 22)
    assert b @ b.T == pytest.approx(np.eye(3), abs=1e-12)
    assert np.cross(b[0], b[1]) == pytest.approx(b[2], abs=1e-12)
    assert b[1][2] > 0  # up on screen is up in the body


def test_a_cube_fills_its_projected_outline():
    # Looking straight along -x (azimuth 0, elevation 0) a cube is a square on screen.
    img, ids = rasterize([Mesh(cube((0, 0, 0)), _CUBE_T, "orange")], 200, 200, 0.0, 0.0, margin=0.1)
    drawn = ids >= 0
    rows, cols = np.nonzero(drawn)
    assert rows.min() == pytest.approx(20, abs=1) and rows.max() == pytest.approx(179, abs=1)
    assert cols.min() == pytest.approx(20, abs=1) and cols.max() == pytest.approx(179, abs=1)
    assert drawn.sum() == pytest.approx(160 * 160, rel=0.02)  # no holes between the two triangles of a face
    assert np.all(img[~drawn] == 1.0)  # white background


def test_the_nearer_part_hides_the_farther():
    # Seen from +x, the cube at x = 20 is in front of the one at x = 0 (same y, z): only it is visible.
    near, far = Mesh(cube((20, 0, 0)), _CUBE_T, "royalblue"), Mesh(cube((0, 0, 0)), _CUBE_T, "orange")
    for order, k_near in (([near, far], 0), ([far, near], 1)):
        _, ids = rasterize(order, 100, 100, 0.0, 0.0)
        assert set(np.unique(ids[ids >= 0]).tolist()) == {k_near}
    # Side by side (apart in y) both show.
    _, ids = rasterize([Mesh(cube((0, -8, 0)), _CUBE_T, "gold"), Mesh(cube((0, 8, 0)), _CUBE_T, "tan")], 100, 60,
                       0.0, 0.0)
    assert set(np.unique(ids).tolist()) == {-1, 0, 1}


def test_png_is_written_with_outlines(tmp_path):
    from PIL import Image

    p = render_png([Mesh(cube((0, 0, 0)), _CUBE_T, "orange")], tmp_path / "a.png", 120, 80, title="cube")
    im = np.asarray(Image.open(p).convert("RGB"))
    assert im.shape == (80, 120, 3)
    dark = (im.sum(axis=2) < 200).sum()
    assert dark > 50  # outline and title


def test_nothing_to_render_is_an_error(tmp_path):
    with pytest.raises(CadgenError):
        render_png([], tmp_path / "a.png")
    with pytest.raises(CadgenError, match="colour"):
        rasterize([Mesh(cube((0, 0, 0)), _CUBE_T, "no-such-colour")], 10, 10)


def test_background_returns_and_reraises(tmp_path):
    assert Background(lambda: 6 * 7).result() == 42

    def fail():
        raise CadgenError("disk full", field="outputs")

    with pytest.raises(CadgenError, match="disk full"):
        Background(fail).result()

    class Odd(Exception):
        def __init__(self, a, b):  # does not pickle back (two required arguments)
            super().__init__(f"{a}{b}")
            self.lock = __import__("threading").Lock()

    def odd():
        raise Odd(1, 2)

    with pytest.raises(RuntimeError, match="Odd"):
        Background(odd).result()
    # The child writes into the folder the parent sees.
    Background(lambda: (tmp_path / "x.txt").write_text("from the child")).result()
    assert (tmp_path / "x.txt").read_text() == "from the child"


def test_closed_meshes_drawn_without_their_far_faces_look_the_same():
    # The walker's parts as the pictures place them, one of them mirrored: leaving out the faces turned away
    # (closed meshes) draws the same picture as drawing every face.
    import dataclasses

    import manifold3d

    from cadgen.cad import Instance
    from cadgen.render import assembly_meshes

    gear = manifold3d.Manifold.cylinder(3.0, 10.0, circular_segments=12) - manifold3d.Manifold.cube((4, 4, 8), True)
    bar = manifold3d.Manifold.cube((30.0, 6.0, 3.0))
    turn, mirror = np.eye(4), np.diag([1.0, -1.0, 1.0, 1.0])
    turn[:3, 3] = (5.0, 2.0, 4.0)
    mirror[:3, 3] = (0.0, -20.0, 0.0)
    inst = [Instance(f"p{k}", None, "g", kind, None, m[None], None, None)
            for k, (kind, m) in enumerate((("spur_gear", np.eye(4)), ("crank_bar", turn), ("link_plate", mirror)))]
    meshes = assembly_meshes(inst, [gear, bar, bar], 0)
    assert all(m.closed for m in meshes)
    for az, el in ((-50.0, 22.0), (130.0, -30.0), (0.0, 89.0)):
        culled = rasterize(meshes, 160, 120, az, el)
        full = rasterize([dataclasses.replace(m, closed=False) for m in meshes], 160, 120, az, el)
        assert np.array_equal(culled[1], full[1]) and np.allclose(culled[0], full[0])
