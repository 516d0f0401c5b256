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
