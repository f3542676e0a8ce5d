"""Estimating bodies from 2D keypoints (taught in ``notebooks/04_from_2d_to_3d.ipynb``).

=================  ==================================================================
``prior``          :class:`~actionkit.estimate.prior.PosePrior`: SMPLify's pose prior,
                   a mixture of 8 full-covariance Gaussians over the 69 body-pose
                   values, fitted by EM in JAX on a dataset's training frames and
                   evaluated as the max over components; ``.npz`` in and out, cached
``regressor``      the frozen regressor (the PHD / VIBE stand-in), flax nnx: keypoint
                   encoder, causal temporal convolutions, iterative error feedback
``train``          its training on the synthetic training split, cached regressors,
                   and out-of-fold estimates of every clip (:func:`estimates`)
``refine``         the refinement (the SMPLify / PARE stand-in): optax fits pose,
                   camera and one shape per clip to the visible keypoints under priors
``results``        both estimators and the mean-pose baseline scored on a test split
``exercises``      notebook 04's checks (Procrustes, dynamic time warping)
=================  ==================================================================

Submodules are imported explicitly (``from actionkit.estimate import prior``); this
file imports none of them, so ``import actionkit.estimate`` stays instant.
"""
