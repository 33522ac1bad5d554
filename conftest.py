# The suite-wide pytest plugins (CI skip policy and what-ran summary; the shared fixtures), from
# cospeech_ros/test, which pytest.ini puts on sys.path. Plugins here rather than in a test
# folder's conftest so that every package's tests share one copy.
pytest_plugins = ['suite_policy', 'shared_fixtures']
