"""The memory-guided motion predictor of Sun et al. 2021, its baselines and its tables
(taught in ``notebooks/05_memory_guided_prediction.ipynb`` and ``06_ablations.ipynb``).

=================  ==================================================================
``data``           windows of 15 observed + 30 future frames: the frozen regressor's
                   θ, β, Π as input, the truth as target; cached per dataset
``model``          the predictor in flax nnx: FC-ReLU-BN encoders and decoders, three
                   LSTMs, the query-read over the bank (Eq. 3-5); the PHD-style
                   causal convolution and the ablations as config switches
``classifiers``    the action recogniser (its top class picks the bank) and the
                   skeleton classifier behind the action-constraint loss
``train``          the losses (Eq. 6-10), the two-stage SGD, data parallelism over
                   local devices, prediction, ``.npz`` files
``baselines``      Oracle, Constant, Nearest Neighbor
``evaluate``       PA-MPJPE and PCK per future frame, with and without DTW
``tables``         result records (JSON), means and Student-t intervals over seeds,
                   markdown and figures
``experiments``    Tables 1-6 on both datasets over seeds, every run cached
``exercises``      notebook 05's checks
=================  ==================================================================

Submodules are imported explicitly (``from actionkit.predict import model``); this file
imports none of them.
"""
