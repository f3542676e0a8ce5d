"""Motion data on the SMPL body: BVH import, CMU retargeting, a synthetic action
generator and one dataset API (taught in ``notebooks/02_motion_data.ipynb``)."""
