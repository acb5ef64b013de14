"""The record a run writes, below the loop: trace, summary and the files of a run folder."""
