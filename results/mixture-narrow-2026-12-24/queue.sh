#!/bin/bash
# seeds 3-5 after the first run.sh (seeds 1, 2; pid 18287) ends
while kill -0 18287 2>/dev/null >/dev/null; do sleep 10; done
exec ./run.sh 3 4 5
