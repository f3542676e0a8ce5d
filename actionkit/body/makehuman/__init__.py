"""The CC0 MakeHuman hm08 body: base mesh, CMU-named rig, skinning weights, macro shape targets.

``assets`` reads the packaged files (numpy only); ``macro`` turns MakeHuman's macro
sliders (gender, age, muscle, weight, height, proportions) into shaped vertices.
"""
