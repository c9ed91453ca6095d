"""People in the loop: a person plays a responder (or the drone) in the browser while the
drone plans live; every episode is stored in the results store (``airsar play``).

The web server needs the optional extra ``pip install 'airsar-marl[play]'``; the sessions
and the message protocol do not.
"""
