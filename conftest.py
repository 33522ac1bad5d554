# The suite-wide pytest plugin (CI skip policy, what-ran summary); pytest.ini puts its folder on
# sys.path. A plugin here rather than in a test folder's conftest so both folders share one copy.
pytest_plugins = ['suite_policy']
