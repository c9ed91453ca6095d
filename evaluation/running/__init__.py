"""Running episodes: one episode (the drone, the responders and the seeding), the tasks an
experiment expands to, and the runner that plays them serially, on local processes or on
Ray, into the results store."""
