"""What the runs leave: the results store, the summaries, statistics and labels, the reports
and figures, replays, and the certified bounds the reports compare with."""
