"""A folder the fake runners may log to, set before the campaign pool's forkserver starts: its
workers fork from it and keep the environment it started with, so a variable a test sets
later never reaches them."""
import os
import tempfile

os.environ.setdefault("M4_TEST_RUN_LOG_DIR", tempfile.mkdtemp(prefix="m4-campaign-runs-"))
