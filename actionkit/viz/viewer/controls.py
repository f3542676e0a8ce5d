"""Sliders for a :class:`~.body_view.BodyView`: shape betas and one rotation per joint
(:func:`shape_pose_controls`), and :func:`body_explorer`, the body beside its sliders
(called in ``notebooks/01_build_smpl.ipynb``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ...body.skeleton import SMPL_JOINT_NAMES
from .body_view import BodyView
from .mode import StaticView, viewer_mode

DEFAULT_JOINTS = ("left_shoulder", "left_elbow", "right_shoulder", "right_elbow",
                  "left_hip", "left_knee", "spine1", "neck")  # fmt: skip
# the axis (0 x, 1 y, 2 z, in SMPL's rest frames) each joint slider turns about:
# arms are along x in the T-pose, so z raises them and y bends the elbow forward;
# legs, spine and neck flex about x. Other joints default to x.
JOINT_AXES = {"left_shoulder": 2, "right_shoulder": 2, "left_collar": 2, "right_collar": 2,
              "left_elbow": 1, "right_elbow": 1, "left_wrist": 1, "right_wrist": 1}  # fmt: skip


def shape_pose_controls(view: BodyView, *, betas: int = 10, joints: Sequence[str] = DEFAULT_JOINTS):
    """Sliders for ``view``: ``betas`` shape sliders and one rotation slider per joint.

    Beta sliders (``beta_1`` ...) span -3..3; a joint slider turns the joint
    by -90..90 degrees about its :data:`JOINT_AXES` axis (the pose's other
    components for that joint are set to zero). Each slider calls
    ``view.update`` on every change. Returns an ``ipywidgets.VBox``.
    """
    import ipywidgets as w

    num = min(int(betas), len(view.betas))
    style = {"description_width": "7em"}
    beta_sliders = []
    for i in range(num):
        s = w.FloatSlider(value=float(view.betas[i]), min=-3.0, max=3.0, step=0.1, style=style,
                          description=f"beta_{i + 1}", continuous_update=True)  # fmt: skip
        s.add_class("actionkit-beta-slider")
        beta_sliders.append(s)

    def on_beta(_change):
        view.update(betas=[s.value for s in beta_sliders])

    joint_sliders = []
    for name in joints:
        j = SMPL_JOINT_NAMES.index(name)
        axis = JOINT_AXES.get(name, 0)
        s = w.FloatSlider(value=float(np.degrees(view.pose[3 * j + axis])), min=-90.0, max=90.0,
                          step=1.0, description=name, continuous_update=True,
                          style=style)  # fmt: skip
        s.add_class("actionkit-joint-slider")

        def on_joint(change, j=j, axis=axis):
            pose = view.pose.copy()
            pose[3 * j : 3 * j + 3] = 0.0
            pose[3 * j + axis] = np.radians(change["new"])
            view.update(pose=pose)

        s.observe(on_joint, names="value")
        joint_sliders.append(s)
    for s in beta_sliders:
        s.observe(on_beta, names="value")
    return w.VBox([w.HTML("<b>shape</b>"), *beta_sliders, w.HTML("<b>pose</b>"), *joint_sliders])


def body_explorer(model, **kwargs):
    """A body with shape and pose sliders beside it (taught in ``01_build_smpl.ipynb``).

    Interactive mode: an ``ipywidgets.HBox`` (view | sliders). Static mode: a
    :class:`StaticView` of the body and a line saying where the sliders appear.
    ``kwargs`` go to :class:`BodyView`.
    """
    view = BodyView(model, **kwargs)
    if viewer_mode() == "static":
        return StaticView(view.image, "(drag to turn and shape sliders appear in a live "
                                      "JupyterLab kernel)")  # fmt: skip
    import ipywidgets as w

    box = w.HBox([view.widget, shape_pose_controls(view)])
    box.view = view  # so code can reach the BodyView behind the widget
    return box
