"""Fault campaigns: TOML sweeps over scenario parameters, run on local worker processes or a
Ray cluster, with resumable CSV results, a JSON summary and plots."""
from sitl.campaign.sweep import Campaign, CampaignError, RunSpec, load, parse, validate_key

__all__ = ["Campaign", "CampaignError", "RunSpec", "load", "parse", "validate_key", "run_campaign"]


def run_campaign(*args, **kwargs):
    from sitl.campaign.campaign import run_campaign as _run
    return _run(*args, **kwargs)
