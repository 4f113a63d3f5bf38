from kdh_kb.cli.main import main

raise SystemExit(main())
