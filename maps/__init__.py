"""Built-in map files, installed as package data of qrnav_prob.maps."""
