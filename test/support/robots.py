"""Robot files for tests."""


def robot_dict(**changes):
    """The reference robot as a dict (SI units), with top-level changes applied."""
    data = {
        "name": "test-robot",
        "length_unit": "m",
        "winches": [[-3.259, -0.475, 8.826], [9.421, -3.482, 11.555], [9.538, 3.797, 11.533],
                    [5.57, 20.414, 8.704], [-2.505, 16.81, 8.649], [-3.342, 9.421, 8.788]],
        "attachments": [[-0.1, -0.93, -0.03], [0.1, -0.93, -0.03], [0.27, 0.5, -0.07],
                        [0.27, 0.5, -0.07], [-0.27, 0.5, -0.07], [-0.27, 0.5, -0.07]],
        "cable": {"young_modulus": 1e11, "diameter": 0.004, "linear_density": 0.079,
                  "max_tension": 13734.0},
        "platform": {"mass": 100.0},
        "ground_altitude": 0.0,
        "cross_section": {"altitude": 2.0, "rpy": [0.0, 0.0, 0.0], "start": [3.0, 8.0]},
    }
    data.update(changes)
    return data


def cogiro_with(**cable):
    """The built-in CoGiRo-size-8 robot with its cable block's keys changed
    (e.g. linear_density for the weightless limit)."""
    import yaml

    from cdpr_workspace.model.robot import robot_from_dict, share_file

    data = yaml.safe_load(share_file("config", "cogiro_8.yaml").read_text())
    data["cable"].update(cable)
    return robot_from_dict(data, source="cogiro_8.yaml")
