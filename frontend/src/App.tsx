import { Route, Routes } from "react-router-dom";

import { AuditPage } from "./audit/AuditPage";
import { LoginPage } from "./auth/LoginPage";
import { RequireAuth } from "./auth/RequireAuth";
import { BudgetTemplatesPage } from "./budgets/BudgetTemplatesPage";
import { CertificateListPage } from "./certificates/CertificateListPage";
import { VerifyPage } from "./certificates/VerifyPage";
import { ComparisonCreatePage } from "./comparisons/ComparisonCreatePage";
import { ComparisonListPage } from "./comparisons/ComparisonListPage";
import { ComparisonPage } from "./comparisons/ComparisonPage";
import { DashboardPage } from "./dashboard/DashboardPage";
import { InstrumentCreatePage } from "./instruments/InstrumentCreatePage";
import { InstrumentListPage } from "./instruments/InstrumentListPage";
import { InstrumentPage } from "./instruments/InstrumentPage";
import { CoilSystemCreatePage } from "./lab/CoilSystemCreatePage";
import { CoilSystemListPage } from "./lab/CoilSystemListPage";
import { CoilSystemPage } from "./lab/CoilSystemPage";
import { AppLayout } from "./layout/AppLayout";
import { ImportRecordPage } from "./runs/ImportRecordPage";
import { RunListPage } from "./runs/RunListPage";
import { RunPage } from "./runs/RunPage";
import { SiteCreatePage } from "./sites/SiteCreatePage";
import { SiteListPage } from "./sites/SiteListPage";
import { SitePage } from "./sites/SitePage";
import { TokensPage } from "./users/TokensPage";
import { UsersPage } from "./users/UsersPage";

export function App() {
  return (
    <Routes>
      <Route path="/login" element={<LoginPage />} />
      {/* public: auditors and customers verify a certificate without logging in */}
      <Route path="/verify" element={<VerifyPage />} />
      <Route
        element={
          <RequireAuth>
            <AppLayout />
          </RequireAuth>
        }
      >
        <Route index element={<DashboardPage />} />
        <Route path="dashboard" element={<DashboardPage />} />
        <Route path="instruments" element={<InstrumentListPage />} />
        <Route path="instruments/new" element={<InstrumentCreatePage />} />
        <Route path="instruments/:instrumentId" element={<InstrumentPage />} />
        <Route path="audit" element={<AuditPage />} />
        <Route path="coil-systems" element={<CoilSystemListPage />} />
        <Route path="coil-systems/new" element={<CoilSystemCreatePage />} />
        <Route path="coil-systems/:coilSystemId" element={<CoilSystemPage />} />
        <Route path="sites" element={<SiteListPage />} />
        <Route path="sites/new" element={<SiteCreatePage />} />
        <Route path="sites/:siteId" element={<SitePage />} />
        <Route path="budget-templates" element={<BudgetTemplatesPage />} />
        <Route path="runs" element={<RunListPage />} />
        <Route path="runs/import" element={<ImportRecordPage />} />
        <Route path="runs/:runId" element={<RunPage />} />
        <Route path="certificates" element={<CertificateListPage />} />
        <Route path="comparisons" element={<ComparisonListPage />} />
        <Route path="comparisons/new" element={<ComparisonCreatePage />} />
        <Route path="comparisons/:comparisonId" element={<ComparisonPage />} />
        <Route path="users" element={<UsersPage />} />
        <Route path="tokens" element={<TokensPage />} />
        <Route path="*" element={<NotFound />} />
      </Route>
    </Routes>
  );
}

function NotFound() {
  return (
    <>
      <h1>Page not found</h1>
      <p>There is nothing at this address.</p>
    </>
  );
}
