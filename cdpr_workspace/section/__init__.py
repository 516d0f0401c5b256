"""The cross-section of the workspace at one altitude (docs/method.md): the
request and the border propagation (border over propagation_kernel), and the
polygonal border between its poses (polygons)."""
