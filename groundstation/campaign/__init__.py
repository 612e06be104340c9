"""HIL campaigns: many seeded flights over a grid of launch conditions and parameters.

* :mod:`space`: the sweep (axes given as ranges or lists, each point flown N times) and the
  inputs of one flight (:class:`~groundstation.campaign.space.FlightSpec`), keyed by all of
  them;
* :mod:`plants`: the one seam through which a flight gets a plant for its physical parameters;
* :mod:`worker`: a flight in a worker process, on the ``b2fc`` that worker keeps
  (:class:`~groundstation.hil.session.HilSession`), as one table row;
* :mod:`table`: the Parquet table, written as parts while the campaign runs and compacted
  at the end; what is recorded (resume);
* :mod:`runner`: the campaign on a local process pool or a Dask cluster, results streamed
  back as they finish, with progress, resume and survival of a dying worker;
* :mod:`plots`: success-rate and RMS-error maps over the two main axes, Fig. 6 bands.

``docs/hil.md`` ("Campaigns") says how to run one on a cluster of several machines.
"""
