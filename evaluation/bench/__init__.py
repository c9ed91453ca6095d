"""``airsar bench``: the timings the benchmarks page quotes, and pomdp_py's POMCP beside ours
on the same model."""
