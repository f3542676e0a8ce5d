# conda-forge equivalent of pyproject.toml:  conda env create -f environment.yml
# tests/test_dependencies.py checks that the two lists name the same packages and pins.
name: actionkit
channels:
  - conda-forge
dependencies:
  - python>=3.11
  - pip
  - numpy>=1.26,<3
  - scipy>=1.11,<2
  - jax>=0.4.36,<0.11
  - optax>=0.2.3,<0.3
  - flax>=0.12,<0.13
  - matplotlib-base>=3.8,<4
  - colour-science>=0.4.4,<0.5
  - tqdm>=4.66,<5
  - pyvista>=0.44,<0.50
  - trimesh>=4.4,<6
  - rtree>=1.2,<2
  - scikit-image>=0.24,<0.27
  # test extra
  - pytest>=8,<10
  - pytest-xdist>=3.8,<4
  - hypothesis>=6.100,<7
  - nbval>=0.11,<0.12
  - nbclient>=0.10,<0.12
  - nbformat>=5.9,<6
  - ipykernel>=6.29,<8
  - ipywidgets>=8.1,<9
  - ipyevents>=2.0,<3
  - scikit-learn>=1.5,<2
  - pip:
      # not packaged on conda-forge under this name: from PyPI
      - fast-simplification>=0.1.7,<0.3
      - -e .
