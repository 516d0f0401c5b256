"""What a figure shows."""


def legend_texts(draw) -> list[str]:
    """The legend entries of the main axes of every figure saved while ``draw()``
    runs (figures are read as written: what a user sees)."""
    import matplotlib.pyplot as plt

    captured: list[str] = []
    original = plt.Figure.savefig

    def spy(fig, *args, **kwargs):
        captured.extend(t.get_text() for t in fig.axes[0].get_legend().get_texts())
        return original(fig, *args, **kwargs)

    plt.Figure.savefig = spy
    try:
        draw()
    finally:
        plt.Figure.savefig = original
    return captured


def axis_labels(draw):
    """(what ``draw()`` returns, {"ylabels": [...], "texts": [...]}): the y labels
    and free texts of every axes of every figure saved while it runs."""
    import matplotlib.pyplot as plt

    captured = {"ylabels": [], "texts": []}
    original = plt.Figure.savefig

    def spy(fig, *args, **kwargs):
        for ax in fig.axes:
            captured["ylabels"].append(ax.get_ylabel())
            captured["texts"].extend(t.get_text() for t in ax.texts)
        return original(fig, *args, **kwargs)

    plt.Figure.savefig = spy
    try:
        result = draw()
    finally:
        plt.Figure.savefig = original
    return result, captured


def polygon_vertices(section):
    """(vertex, its solution, the label of the segment it starts, its margin)
    of every chain of a section's polygons."""
    import numpy as np

    poly = section.polygons
    labels = []
    for chain in poly.chains:
        labels += list(chain.labels) if chain.closed else list(chain.labels) + [chain.labels[-1]]
    vertices = np.concatenate([chain.vertices for chain in poly.chains])
    return zip(vertices, poly.vertex_solutions, labels, poly.vertex_margin)
