from typing import Annotated

from fastapi import APIRouter, Query, status

from gausslab.budgets import service
from gausslab.budgets.schemas import (
    BudgetTemplateCreate,
    BudgetTemplateRead,
    RunBudgetCreate,
    RunBudgetRead,
)
from gausslab.deps import CurrentUser, Operator, Reviewer, SessionDep
from gausslab.pagination import Page, Paging, paginate
from gausslab.runs.models import Procedure

router = APIRouter(tags=["budgets"])


@router.get("/budget-templates")
def list_budget_templates(
    session: SessionDep, _: CurrentUser, paging: Paging,
    procedure: Annotated[Procedure | None, Query(description="only this procedure's")] = None,
    all_versions: Annotated[bool, Query(description="every version, not only the newest of "
                                        "each procedure")] = False,
) -> Page[BudgetTemplateRead]:
    """The budget templates, newest version first (by default only the newest of each
    procedure). The built-in defaults are version 1 of each procedure."""
    service.ensure_builtin_templates(session)
    return paginate(session, service.templates_query(procedure=procedure,
                                                     all_versions=all_versions),
                    paging, BudgetTemplateRead)


@router.get("/budget-templates/{template_id}")
def get_budget_template(session: SessionDep, _: CurrentUser,
                        template_id: int) -> BudgetTemplateRead:
    return BudgetTemplateRead.model_validate(service.get_template(session, template_id))


@router.post("/budget-templates", status_code=status.HTTP_201_CREATED)
def create_budget_template(session: SessionDep, user: Reviewer,
                           data: BudgetTemplateCreate) -> BudgetTemplateRead:
    """A new version of a procedure's template; runs created from now on resolve their
    budget from it. ``based_on_version`` is the newest version read (else 409)."""
    return BudgetTemplateRead.model_validate(service.create_template(session, data, actor=user))


@router.get("/runs/{run_id}/budget")
def get_run_budget(session: SessionDep, user: CurrentUser, run_id: int) -> RunBudgetRead:
    """The run's newest budget version. Version 1 is resolved on the first read from the
    procedure's newest template and the run's instruments (accuracy), certificates in force,
    site (ambient noise) and coil parameters; each row's note says where its value came
    from."""
    run = service.get_run(session, run_id)
    return service.read(service.run_budget(session, run, actor=user), run)


@router.get("/runs/{run_id}/budget/versions")
def list_run_budget_versions(session: SessionDep, user: CurrentUser, run_id: int,
                             paging: Paging) -> Page[RunBudgetRead]:
    """Every version of the run's budget, oldest first."""
    run = service.get_run(session, run_id)
    return service.run_budget_versions(session, run, paging, actor=user)


@router.post("/runs/{run_id}/budget", status_code=status.HTTP_201_CREATED)
def create_run_budget_version(session: SessionDep, user: Operator, run_id: int,
                              data: RunBudgetCreate) -> RunBudgetRead:
    """Edit the run's budget before it is solved: a new version (``version`` is the one
    read, else 409). A row whose value changed becomes ``entered``. Once the solve has
    started the budget is fixed (409)."""
    budget, run = service.create_run_budget_version(session, run_id, data, actor=user)
    return service.read(budget, run)
