from trialrunner.cli import main

raise SystemExit(main())
