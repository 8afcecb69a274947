"""numerics.yarn_loops: each loop's face is where most of its points lie; its centroid is the
mean of its points in faces."""

import numpy as np

from stitchmesh.numerics.yarn_loops import loop_centroids, loop_faces


def test_a_loop_belongs_to_the_face_holding_most_of_its_points():
    point_loop = np.array([0, 0, 0, 1, 1, 1, 1, 2])
    point_face = np.array([4, 4, 7, 7, 3, 3, -1, -1])
    # loop 1: faces 7, 3, 3 (and one point outside): face 3; loop 2 has no face
    assert loop_faces(point_loop, point_face).tolist() == [4, 3, -1]


def test_centroids_leave_out_points_outside_every_face():
    X = np.array([[0.0, 0, 0], [2, 0, 0], [100, 100, 100], [1, 1, 1], [3, 3, 3]])
    faces, centroids, has = loop_centroids(X, np.array([0, 0, 0, 1, 1]),
                                           np.array([5, 5, -1, 6, 6]))
    assert faces.tolist() == [5, 6] and has.tolist() == [True, True]
    assert np.allclose(centroids, [[1, 0, 0], [2, 2, 2]])


def test_a_rigid_motion_moves_the_centroids_with_it():
    rng = np.random.default_rng(1)
    X = rng.standard_normal((60, 3))
    loop = np.repeat(np.arange(6), 10)
    face = np.repeat(np.arange(6), 10)
    q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    _, c0, _ = loop_centroids(X, loop, face)
    _, c1, _ = loop_centroids(X @ q.T + 5.0, loop, face)
    assert np.allclose(c1, c0 @ q.T + 5.0)
