

def test_max_points_in_memory_default_is_the_library_s():
    import inspect

    from rampgis.cli.assess import assess_command
    from rampgis.pipeline.tasks import MAX_IN_MEMORY_POINTS, RunOptions

    default = inspect.signature(assess_command).parameters["max_points_in_memory"].default
    assert default.default == MAX_IN_MEMORY_POINTS == RunOptions().max_points_in_memory
