# expect: 1:1  mapping of fields
- format: trialrunner.protocol/1
