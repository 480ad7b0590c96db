"""Analysis of finished run folders: star-formation histories from the event log (sfr), time
series from run.log (runlog). Used by hydro sweep's results and figures (hydro.summary)."""
