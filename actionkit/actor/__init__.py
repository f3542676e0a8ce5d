"""ACTOR, the action-conditioned transformer VAE (Petrovich et al. 2021), its evaluation
and the second seed's experiments (taught in ``notebooks/07_actor_vae.ipynb`` and
``08_loss_weight_sweep.ipynb``).

Submodules are imported explicitly (``from actionkit.actor import model``); this file
imports none of them.
"""
