"""The camera model: eq. 1 (projection), eq. 2 (noise std, Appendix A) and the FOV / range test."""

from __future__ import annotations

import math

import numpy as np
import pytest

from occplan.model.camera import Cameras, camera_frame, in_field_of_view, measurement_std, project
from occplan.model.room import CameraModel, Mount


def cams(*specs: tuple[tuple[float, float], float, dict]) -> Cameras:
    """Cameras from (position, heading in radians, CameraModel overrides)."""
    return Cameras.from_mounts(
        [
            Mount(f"c{k}", pos, heading, CameraModel(**model))
            for k, (pos, heading, model) in enumerate(specs)
        ]
    )


def test_hand_worked_projection_and_noise() -> None:
    # Camera at c = (1, 2) with heading cos ψ = 0.6, sin ψ = 0.8 (ψ ≈ 53.13°), FOV 90°, 640 px:
    #   f = 320 / tan(45°) = 320 px.
    # Point x = (5, 4): r = x - c = (4, 2).
    #   d = cos ψ r_x + sin ψ r_y = 0.6*4 + 0.8*2 = 4
    #   h = -sin ψ r_x + cos ψ r_y = -0.8*4 + 0.6*2 = -2   (the point is to the camera's right)
    #   z = f h / d = 320 * -2 / 4 = -160 px                    (eq. 1)
    # Eq. 2 with σ_θ = 0.01, σ_pos = 1, σ_read = 2:
    #   f² (1 + h²/d²)² σ_θ² = 102400 * 1.25² * 1e-4 = 16
    #   f² (h² + d²)/d⁴ σ_pos² = 102400 * 20 / 256   = 8000
    #   σ_read² = 4   ->   σ_v = sqrt(8020) ≈ 89.554 px
    c = cams(((1.0, 2.0), math.atan2(0.8, 0.6), {}))
    x = np.array([[5.0, 4.0]])
    lateral, depth = camera_frame(c, x)
    assert c.focal_px[0] == pytest.approx(320.0)
    assert lateral[0, 0] == pytest.approx(-2.0)
    assert depth[0, 0] == pytest.approx(4.0)
    assert project(c, x)[0, 0] == pytest.approx(-160.0)
    assert measurement_std(c, x)[0, 0] == pytest.approx(math.sqrt(8020.0))
    assert in_field_of_view(c, x)[0, 0]  # 26.6° right of the axis, inside ±45°


def test_point_on_the_left_projects_positive() -> None:
    # Camera at the origin looking along +y: a point at (-1, 10) is to its left, h = +1.
    c = cams(((0.0, 0.0), math.pi / 2, {}))
    z = project(c, np.array([[-1.0, 10.0], [1.0, 10.0]]))[:, 0]
    assert z[0] == pytest.approx(32.0) and z[1] == pytest.approx(-32.0)


def _z(pos: np.ndarray, heading: float, f: float, x: np.ndarray) -> float:
    """Eq. 1 written out independently: z = f h / d in the camera's frame."""
    r = x - pos
    d = math.cos(heading) * r[0] + math.sin(heading) * r[1]
    h = -math.sin(heading) * r[0] + math.cos(heading) * r[1]
    return f * h / d


def test_eq2_matches_finite_differences_of_eq1() -> None:
    # Linearised error propagation: σ_v² ≈ (∂z/∂θ)² σ_θ² + |∂z/∂c|² σ_pos² + σ_read², with the
    # derivatives taken numerically (central differences) on the camera heading and position.
    rng = np.random.default_rng(7)
    for _ in range(40):
        pos = rng.uniform(-50, 50, 2)
        heading = rng.uniform(-math.pi, math.pi)
        model = {
            "fov_deg": rng.uniform(20, 170),
            "image_width_px": rng.uniform(200, 2000),
            "sigma_theta": rng.uniform(0.001, 0.05),
            "sigma_pos": rng.uniform(0.1, 5),
            "sigma_read_px": rng.uniform(0.5, 4),
        }
        c = cams((tuple(pos), heading, model))
        bearing = heading + rng.uniform(-0.95, 0.95) * c.half_fov[0]
        x = pos + rng.uniform(5, 80) * np.array([math.cos(bearing), math.sin(bearing)])
        f = float(c.focal_px[0])
        eps = 1e-6
        dz_dtheta = (_z(pos, heading + eps, f, x) - _z(pos, heading - eps, f, x)) / (2 * eps)
        dz_dc = [
            (_z(pos + e, heading, f, x) - _z(pos - e, heading, f, x)) / (2 * eps)
            for e in (np.array([eps, 0.0]), np.array([0.0, eps]))
        ]
        var = (
            dz_dtheta**2 * model["sigma_theta"] ** 2
            + (dz_dc[0] ** 2 + dz_dc[1] ** 2) * model["sigma_pos"] ** 2
            + model["sigma_read_px"] ** 2
        )
        assert measurement_std(c, x[None])[0, 0] ** 2 == pytest.approx(var, rel=1e-6)
        assert project(c, x[None])[0, 0] == pytest.approx(_z(pos, heading, f, x), rel=1e-12)


def test_vectorised_over_points_and_cameras() -> None:
    rng = np.random.default_rng(3)
    c = cams(*[((rng.uniform(0, 10), rng.uniform(0, 10)), rng.uniform(0, 6), {}) for _ in range(5)])
    pts = rng.uniform(0, 10, (7, 2))
    z = project(c, pts)
    assert z.shape == (7, 5)
    for i in range(5):
        single = project(c.subset([i]), pts)[:, 0]
        np.testing.assert_array_equal(np.isnan(single), np.isnan(z[:, i]))
        np.testing.assert_allclose(single[~np.isnan(single)], z[~np.isnan(z[:, i]), i])
    assert measurement_std(c, pts).shape == (7, 5)
    assert in_field_of_view(c, pts).shape == (7, 5)


@pytest.mark.parametrize("fov_deg", [10.0, 47.0, 90.0, 179.0])
def test_fov_edges(fov_deg: float) -> None:
    # Points 1e-9 rad inside / outside each edge of the wedge, at several distances.
    c = cams(((3.0, -2.0), 0.7, {"fov_deg": fov_deg}))
    hf = math.radians(fov_deg) / 2
    rows, expected = [], []
    for dist in (0.01, 1.0, 1000.0):
        for side in (-1, 1):
            for delta, inside in ((-1e-9, True), (1e-9, False)):
                a = 0.7 + side * (hf + delta)
                rows.append([3.0 + dist * math.cos(a), -2.0 + dist * math.sin(a)])
                expected.append(inside)
    np.testing.assert_array_equal(in_field_of_view(c, np.array(rows))[:, 0], expected)


def test_behind_and_at_the_camera() -> None:
    c = cams(((0.0, 0.0), 0.0, {"fov_deg": 179.0}))
    pts = np.array([[-1.0, 0.0], [-5.0, 3.0], [0.0, 0.0], [0.0, 1.0]])  # behind, behind, at, beside
    assert not in_field_of_view(c, pts).any()
    assert np.isnan(project(c, pts)).all()
    assert np.isnan(measurement_std(c, pts)).all()


def test_max_range() -> None:
    c = cams(((0.0, 0.0), 0.0, {"max_range": 10.0}), ((0.0, 0.0), 0.0, {"max_range": 0.0}))
    pts = np.array([[10.0 * (1 - 1e-9), 0.0], [10.0 * (1 + 1e-9), 0.0], [1e6, 1.0]])
    ok = in_field_of_view(c, pts)
    np.testing.assert_array_equal(ok[:, 0], [True, False, False])
    np.testing.assert_array_equal(ok[:, 1], [True, True, True])  # 0 = unlimited


def test_focal_length_from_fov_and_image_width() -> None:
    # f = (W/2) / tan(fov/2): 640 px at 90° -> 320 px; 1000 px at 47° -> 500 / tan(23.5°).
    c = cams(((0, 0), 0, {}), ((0, 0), 0, {"fov_deg": 47.0, "image_width_px": 1000.0}))
    np.testing.assert_allclose(c.focal_px, [320.0, 500.0 / math.tan(math.radians(23.5))])
    # A point on the FOV edge projects to the edge of the image: |z| = W/2.
    edge = np.array([[10 * math.cos(math.radians(23.4999)), 10 * math.sin(math.radians(23.4999))]])
    assert project(c.subset([1]), edge)[0, 0] == pytest.approx(500.0, rel=1e-5)
