"""The action memory bank (Sun et al. 2021, §3.1.1): a few representative motions
per action class, chosen out of many (taught in ``notebooks/03_memory_bank.ipynb``).

=================  ==================================================================
``dynamics``       clips cut into short- and long-term items ``[Δt, 72]``, on one
                   axis-angle branch and one heading, so L1 distances mean something
``affinity``       Affinity Propagation (Frey & Dueck 2007) in JAX: −L1 similarities,
                   one jitted ``lax.while_loop``; scikit-learn's results in float64
``bank``           :class:`~actionkit.memory.bank.MemoryBank`: per class (or pooled),
                   the exemplars of clusters over 1 % of the items; ``.npz`` in and out
``sources``        the two datasets' training splits, and their banks through the cache
``exercises``      notebook 03's checks (the similarity, the availability message)
=================  ==================================================================
"""
