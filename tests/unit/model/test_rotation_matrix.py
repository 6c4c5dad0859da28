"""rotations.rotation_matrix (the one-pose fast path) equals rotation_matrices and is a rotation."""
from __future__ import annotations

import numpy as np

from cdpr_model.rotations import rotation_matrices, rotation_matrix


def test_rotation_matrix_is_the_scalar_form_of_rotation_matrices():
    rng = np.random.default_rng(7)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    for qi, ri in zip(q, rotation_matrices(q)):
        r = rotation_matrix(qi)
        np.testing.assert_allclose(r, ri, atol=1e-15)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) > 0
    # a quarter turn about z maps x to y (independent oracle)
    h = np.sqrt(0.5)
    np.testing.assert_allclose(rotation_matrix([0, 0, h, h]) @ [1, 0, 0], [0, 1, 0], atol=1e-15)
