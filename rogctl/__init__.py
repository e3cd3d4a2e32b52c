"""rogctl — rollout-guided DAgger (RoG-DAgger) post-training for end-to-end driving on highway-env."""

__version__ = "0.1.0"
