"""Crowd framing (numpy only, kept beside the renderer's tests): everyone in view, tightly."""

import numpy as np
import pytest

from crowd_cache_addon.core.animation import Action, ActionTable
from crowd_cache_addon.core.crowd import scatter
from crowd_cache_addon.render.camera import frame_crowd


def project(camera, points):
    clip = camera.view_projection.astype(np.float64) @ np.c_[points, np.ones(len(points))].T
    return (clip[:3] / clip[3]).T


@pytest.mark.parametrize("aspect", [16 / 9, 1.0, 0.6])
def test_above_sees_every_agent_and_fills_the_frame(aspect):
    crowd = scatter(ActionTable([Action("walk", 9)]), 300, seed=5, spacing=1.2)
    bounds = (np.array([-0.3, -0.2, 0.0]), np.array([0.3, 0.2, 1.8]))
    camera = frame_crowd(crowd.transforms, bounds, aspect, "above")
    feet = crowd.transforms[:, :, 3]
    heads = feet + [0.0, 0.0, 1.8]
    ndc = project(camera, np.concatenate([feet, heads]))
    assert np.all(np.abs(ndc) <= 1.0)  # inside the frustum, depth included
    span = ndc[:, :2].max(axis=0) - ndc[:, :2].min(axis=0)
    assert span.max() > 1.6  # the crowd spans most of the frame along one axis at least
    # The key light comes from above.
    assert camera.light[2] > 0.3 and abs(np.linalg.norm(camera.light[:3]) - 1) < 1e-6


def test_eye_view_is_low_and_zoomed_in():
    crowd = scatter(ActionTable([Action("walk", 9)]), 400, seed=1)
    bounds = (np.array([-0.3, -0.2, 0.0]), np.array([0.3, 0.2, 1.8]))
    camera = frame_crowd(crowd.transforms, bounds, 16 / 9, "eye")
    eye = -camera.view[:3, :3].T @ camera.view[:3, 3]
    centre = crowd.transforms[:, :, 3].mean(axis=0)
    elevation = np.degrees(np.arctan2(eye[2] - 0.9, np.linalg.norm(eye[:2] - centre[:2])))
    assert 0 < elevation < 15
    ndc = project(camera, crowd.transforms[:, :, 3] + [0.0, 0.0, 0.9])
    inside = np.all(np.abs(ndc[:, :2]) <= 1.0, axis=1)
    assert 0.2 < inside.mean() < 1.0  # into the crowd: some of it runs out of the picture
