"""Chapter 00-01, the body: rotations, the kinematic tree, the SMPL forward pass,
model files, skinning and fitting, a toy model, and the kit's own MakeHuman body.

| module | what | notebook |
|---|---|---|
| ``skeleton`` | SMPL's 24 joints and parents | 00 |
| ``rotations`` | axis-angle (Rodrigues), quaternions, 6D | 00 |
| ``kinematics`` | forward kinematics over a parent list | 00 |
| ``smpl`` | the SMPL forward pass, step by step | 00 |
| ``smpl_io`` | SMPL model files (``.npz``, official ``.pkl``) | 00 |
| ``toy_model`` | a random valid model for tests | 00 |
| ``skinning`` | dual-quaternion skinning | 01 |
| ``fitting`` | pose-blend-shape and regressor fits | 01 |
| ``evaluate`` | skinning errors per region, the candy-wrapper sweep, shape sizes | 01 |
| ``makehuman`` | the kit's body from CC0 MakeHuman assets | 01 |
| ``exercises`` | the checks of notebooks 00 and 01 | 00, 01 |
"""
